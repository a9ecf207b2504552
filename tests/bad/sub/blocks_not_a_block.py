from blockflow.registry import register


@register("not_a_block_test")
class NotABlock:
    """Registered, but not a Block."""
