"""The quarter car's two bodies as a co-simulation FMU (built with pythonfmu by
`quarter_car.build_bodies_fmu`): the wheel carrier on the tire spring over the road bump and
the body on its support spring, driven by the bushing forces F1 (on the wheel carrier) and
F2 (on the body), held over each communication step (the engines send no derivatives).
Outputs: the sleeve displacements x1 (wheel carrier) and x2 (body) and their velocities.
Plain Python (math only): the FMU runs in whatever interpreter the importer embeds.

    m_w x1'' = k_t (r(t) - x1) + F1,   m_b x2'' = -k_s x2 + F2,
    r(t) = bump (1 - cos(2 pi t / t_bump)) / 2 on [0, t_bump], 0 after.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

# the car of scripts/quarter_car.py
CAR = dict(m_w=30.0, m_b=300.0, k_t=2.0e5, k_s=3.0e4, bump=0.02, t_bump=0.02)
# internal RK4 step: (omega h)^4 / 120 with omega = sqrt(k_t / m_w) = 82 1/s is ~1e-18
SUBSTEP = 1e-5


class QuarterCarBodies(Fmi2Slave):
    author = "FractionalIsolator developers"
    description = "Wheel carrier and body of the quarter car, forces F1, F2 in, displacements x1, x2 out"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.F1 = 0.0
        self.F2 = 0.0
        self.x1 = 0.0
        self.v1 = 0.0
        self.x2 = 0.0
        self.v2 = 0.0
        for n, desc in [("F1", "bushing force on the wheel carrier [N]"), ("F2", "bushing force on the body [N]")]:
            self.register_variable(Real(n, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=desc))
        for n, desc in [("x1", "wheel carrier displacement [m]"), ("v1", "wheel carrier velocity [m/s]"),
                        ("x2", "body displacement [m]"), ("v2", "body velocity [m/s]")]:
            self.register_variable(Real(n, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        description=desc))

    def _rhs(self, t, w):
        c = CAR
        r = c["bump"] * (1 - math.cos(2 * math.pi * t / c["t_bump"])) / 2 if 0 <= t <= c["t_bump"] else 0.0
        x1, v1, x2, v2 = w
        return (v1, (c["k_t"] * (r - x1) + self.F1) / c["m_w"], v2, (-c["k_s"] * x2 + self.F2) / c["m_b"])

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / SUBSTEP - 1e-9))
        h = step_size / n
        w = (self.x1, self.v1, self.x2, self.v2)
        t = current_time
        for i in range(n):
            # the bump ends on a communication point: evaluate r on the step's side of it
            k1 = self._rhs(t, w)
            k2 = self._rhs(t + h / 2, tuple(a + h / 2 * b for a, b in zip(w, k1)))
            k3 = self._rhs(t + h / 2, tuple(a + h / 2 * b for a, b in zip(w, k2)))
            k4 = self._rhs(t + h, tuple(a + h * b for a, b in zip(w, k3)))
            w = tuple(a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(w, k1, k2, k3, k4))
            t = current_time + (i + 1) * h
        self.x1, self.v1, self.x2, self.v2 = w
        return True
