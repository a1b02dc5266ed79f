"""Types of the compiled plant step (``_fastcore.c``, see ``integrator.make_compiled_stepper``)."""

from typing import Any

from slidercrank_interface.sample import Sample

class Stepper:
    def __init__(
        self,
        mechanism: tuple[float, ...],
        h: float,
        max_angle: float,
        substep_speed: float,
        max_substeps: int,
        error: type[Exception],
        sample_type: type[Sample] | None = None,
    ) -> None: ...
    def step(
        self, theta: float, theta_dot: float, force: float, /
    ) -> tuple[float, float, float]: ...
    def advance(
        self, theta: float, theta_dot: float, force: float, /
    ) -> tuple[float, float, float, float, float, float]: ...
    def advance_sample(
        self, theta: float, theta_dot: float, force: float, t: float, /
    ) -> Sample: ...
    def sample(
        self,
        t: float,
        theta: float,
        theta_dot: float,
        x_p: float,
        v_p: float,
        rod_load_x: float,
        rod_load_y: float,
        force: float,
        /,
    ) -> Sample: ...
    def split(self, theta: float, theta_dot: float, /) -> tuple[float, float]: ...
    def pin_state(
        self, theta: float, theta_dot: float, theta_ddot: float, force: float, /
    ) -> tuple[float, float, float, float]: ...

def sample_columns(samples: list[Any], sample_type: type[Sample], /) -> bytes | None: ...
