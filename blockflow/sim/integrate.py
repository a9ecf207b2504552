"""The one integrator of the simulated plants: the classical Runge–Kutta method (RK4).

A plant's dynamics is a kernel `rates(x, u, c)`: the state vector's time derivative for the
state x, the input u (held over the step) and the constants c (see `kernel`). `rk4(rates)`
makes the kernel that advances x:

    k1 = f(x),  k2 = f(x + h/2 k1),  k3 = f(x + h/2 k2),  k4 = f(x + h k3)
    x  ← x + h/6 (k1 + 2 k2 + 2 k3 + k4)

`steps` times with the step h. (numba cannot cache a kernel that takes another kernel as an
argument, so the rates are bound here, once per plant, instead of passed per call.)
"""

from __future__ import annotations

from ..compiler.jit import kernel, vector


@kernel
def shifted(x, a, k):
    """x + a k, a new vector (an RK4 stage's state)."""
    out = vector(len(x))
    for i in range(len(x)):
        out[i] = x[i] + a * k[i]
    return out


def rk4(rates):
    """The kernel `step(x, u, c, h, steps)`: `steps` RK4 steps of h of dx/dt = rates(x, u, c).
    Call it from the plant's own kernel (numba caches that one, keyed by the plant's file)."""
    f = rates       # compiled: inlined into the step (numba caches this closure: `rates` is
                    # a plain function, pickled by name; a compiled one would not be)

    def step(x, u, c, h, steps):
        n = len(x)
        half = 0.5 * h
        sixth = h / 6.0
        for _ in range(steps):
            k1 = f(x, u, c)
            k2 = f(shifted(x, half, k1), u, c)
            k3 = f(shifted(x, half, k2), u, c)
            k4 = f(shifted(x, h, k3), u, c)
            x_next = vector(n)
            for i in range(n):
                x_next[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            x = x_next
        return x

    step.__qualname__ = step.__name__ = f"rk4_{rates.__name__}"
    step.__module__ = rates.__module__
    return kernel(step)
