raise RuntimeError("no hardware here")
