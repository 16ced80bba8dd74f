"""Type stubs of the private compiled module ``quadgym._core`` (checked with ``mypy.stubtest``)."""

from typing import TypeAlias, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RRD_ENTITY_PATHS",
    "Expert",
    "QuadEnv",
    "QuadVecEnv",
    "__version__",
    "_bench_raw_batch",
    "_raise_panic_for_tests",
    "benchmark_metrics",
    "episode_metrics",
    "plot_lines",
    "simulate",
]

__version__: str
RRD_ENTITY_PATHS: list[str]

@final
class QuadEnv:
    def __new__(cls, config_json: str) -> QuadEnv: ...
    @staticmethod
    def from_snapshot_json(snapshot_json: str) -> QuadEnv: ...
    def snapshot_json(self) -> str: ...
    def config_json(self) -> str: ...
    @property
    def action_size(self) -> int: ...
    @property
    def observation_size(self) -> int: ...
    def observation_bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]: ...
    def reset(self, seed: int | None = None) -> NDArray[np.float32]: ...
    def step(
        self, action: NDArray[np.float32] | NDArray[np.float64]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, float], str | None]: ...
    @property
    def state(self) -> NDArray[np.float64] | None: ...
    @property
    def rotor_speeds(self) -> NDArray[np.float64] | None: ...
    @property
    def last_input(self) -> NDArray[np.float64]: ...
    @property
    def reference(self) -> NDArray[np.float64] | None: ...
    @property
    def time_secs(self) -> float: ...
    @property
    def episode_seed(self) -> int | None: ...
    @property
    def plant_mass_kg(self) -> float | None: ...
    @property
    def wind_force(self) -> NDArray[np.float64]: ...
    def expert_action(self, name: str) -> NDArray[np.float32]: ...
    def attach_recorder(
        self,
        *,
        mcap: str | None = None,
        rrd: str | None = None,
        spawn: bool = False,
        connect: str | None = None,
        rate_hz: float = 100.0,
        run_id: str = "quadgym",
        label: str = "policy",
    ) -> None: ...
    def detach_recorder(self) -> None: ...

@final
class Expert:
    def __new__(cls, config_json: str) -> Expert: ...
    @property
    def name(self) -> str: ...
    def config_json(self) -> str: ...
    def reset(self) -> None: ...
    def __call__(
        self, t_secs: float, state: NDArray[np.float64], reference: NDArray[np.float64]
    ) -> NDArray[np.float64]: ...
    def internals(self) -> dict[str, object]: ...

def benchmark_metrics(scenario: str, controller_json: str, seed: int = 0) -> dict[str, object]: ...
def episode_metrics(
    scenario: str,
    time_secs: NDArray[np.float64],
    states: NDArray[np.float64],
    references: NDArray[np.float64],
    inputs: NDArray[np.float64],
    control_dt_secs: float,
) -> dict[str, object]: ...
def simulate(scenario_json: str, inputs: NDArray[np.float64], seed: int) -> NDArray[np.float64]: ...
def plot_lines(
    path: str,
    title: str,
    x_label: str,
    y_label: str,
    series: list[tuple[str, NDArray[np.float64], NDArray[np.float64]]],
) -> None: ...
def _raise_panic_for_tests() -> None: ...
def _bench_raw_batch(num_envs: int, steps: int, threads: int) -> float: ...

# (observations, rewards, terminated, truncated, reward terms, (env, termination reason), (env, final observation))
_BatchResult: TypeAlias = tuple[
    NDArray[np.float32],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.bool_],
    dict[str, NDArray[np.float64]],
    list[tuple[int, str]],
    list[tuple[int, NDArray[np.float32]]],
]

@final
class QuadVecEnv:
    def __new__(cls, config_json: str, num_envs: int, threads: int, same_step: bool = False) -> QuadVecEnv: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def threads(self) -> int: ...
    def reset(self, seed: int | None = None, mask: NDArray[np.bool_] | None = None) -> _BatchResult: ...
    def step(self, actions: NDArray[np.float64]) -> _BatchResult: ...
    def expert_actions(self, name: str) -> NDArray[np.float32]: ...
    def states(self) -> NDArray[np.float64]: ...
    def attach_recorder(
        self,
        envs: list[int],
        *,
        mcap: str | None = None,
        rrd: str | None = None,
        spawn: bool = False,
        connect: str | None = None,
        rate_hz: float = 100.0,
        run_id: str = "quadgym",
        label: str = "policy",
    ) -> None: ...
    def detach_recorder(self) -> None: ...
