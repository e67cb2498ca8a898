"""The paper's approximate van der Pol model (eq. 31 inverted, Table 1) written as a user's
inverse model, ``inverse(ddq_def, dq, q, p) -> u``, with ``p = [k, a, b1, b2, m]``.

Use it from Python::

    import rfpt
    from vdp_model import vdp_inverse
    model = rfpt.Model.from_function(vdp_inverse, params={"k": 100.0, "a": 1.0, "b1": 1.0,
                                                          "b2": 2.0, "m": 1.0})
    ctrl = rfpt.RFPTConfig(model=model)

or from a scenario (``vdp_model.toml`` beside this file).  ``vdp_model.c`` is the same model
in C for the firmware (the prototype ``rfpt export c`` writes).
"""


def vdp_inverse(ddq, dq, q, p):
    """Force [N] that the model needs for acceleration ``ddq`` [m/s^2] at ``(dq, q)``."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    return m * ddq + k * q - b1 * (a * a - q * q) * dq + b2 * dq
