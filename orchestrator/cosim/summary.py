"""What a run reports: status, step counts, timings and the summarized channels."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

#: Channel-name patterns summarized at the end of a run: maximum and final value.
SUMMARY_MAX = ("*.eps",)
SUMMARY_FINAL = ("*.speed_ratio",)


@dataclass
class RunSummary:
    """The outcome of :func:`~orchestrator.cosim.master.run_system`."""

    status: str
    message: str
    steps: int
    wall_time: float
    results_path: Path | None
    sim_time: float = 0.0
    start_time: float = 0.0
    stop_time: float = 0.0
    rejected_steps: int = 0
    loop_time: float = 0.0
    fmi_time: float = 0.0
    setup_time: float = 0.0
    fmi_time_per_fmu: dict = field(default_factory=dict)
    channel_max: dict = field(default_factory=dict)
    channel_final: dict = field(default_factory=dict)
    failed_component: str | None = None
    failed_variable: str | None = None
    out_dir: Path | None = None
    rows: int = 0

    @property
    def us_per_step(self) -> float:
        return 1e6 * self.loop_time / self.steps if self.steps else float("nan")

    @property
    def master_us_per_step(self) -> float:
        """Time per macro step outside the FMUs' fmi2SetReal/DoStep/GetReal calls (master overhead,
        including the output recording and its extra get calls)."""
        return 1e6 * (self.loop_time - self.fmi_time) / self.steps if self.steps else float("nan")

    def format(self) -> str:
        lines = [
            f"status:          {self.status}" + (f" ({self.message})" if self.message else ""),
            f"simulated:       {self.start_time:g} s -> {self.sim_time:.6g} s of {self.stop_time:g} s",
            f"macro steps:     {self.steps}" + (f" (+{self.rejected_steps} rejected)" if self.rejected_steps else ""),
            f"wall time:       {self.wall_time:.1f} s (setup {self.setup_time:.1f} s, loop {self.loop_time:.1f} s)",
            f"per macro step:  {self.us_per_step:.1f} us (FMUs {1e6 * self.fmi_time / max(self.steps, 1):.1f} us, "
            f"master {self.master_us_per_step:.1f} us)",
        ]
        if self.fmi_time_per_fmu and self.steps:
            lines.append("  per FMU:       " + ", ".join(
                f"{k} {1e6 * v / self.steps:.1f} us" for k, v in self.fmi_time_per_fmu.items()))
        if self.channel_max:
            lines.append("max:             " + ", ".join(f"{k} {v:.4g}" for k, v in self.channel_max.items()))
        if self.channel_final:
            lines.append("final:           " + ", ".join(f"{k} {v:.4g}" for k, v in self.channel_final.items()))
        if self.results_path:
            lines.append(f"results:         {self.results_path} ({self.rows} rows)")
        return "\n".join(lines)
