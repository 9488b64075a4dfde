"""What a run leaves behind: ``summary.json`` and a plot of the approach.

Every file is written to a temporary name in the output folder first and then
renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from landsim.fileio import atomic_path, write_atomic
from landsim.judge import touchdown_record
from landsim.sim import Simulation

__all__ = ["FrameSaver", "summarise", "write_json", "write_atomic", "plot_approach", "format_summary"]


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def _r(v: float, nd: int = 4) -> float | None:
    """Round for the summary (None for non-finite)."""
    v = float(v)
    return round(v, nd) if math.isfinite(v) else None


def summarise(sim: Simulation, *, controller: str) -> dict[str, Any]:
    """The run's summary as plain data (the content of ``summary.json``)."""
    sc = sim.scenario
    log = sim.logged()
    td = sim.touchdown()
    out: dict[str, Any] = {
        "outcome": sim.outcome.value,
        "reason": sim.reason,
        "scenario": sc.name,
        "scenario_file": Path(sc.source).name if sc.source else "",
        "seed": sim.seed,
        "controller": controller,
        "flight_time_s": _r(log["t_s"][-1], 3),
        "touchdown": None,
    }
    if td is not None:
        out["touchdown"] = {k: v if k == "gear_units" else _r(v, 3) for k, v in touchdown_record(td).items()}
        ground = log["on_ground"] > 0.5
        if ground.any():
            i = int(np.argmax(ground))
            out["rollout_m"] = _r(log["x_m"][-1] - log["x_m"][i], 2)
    out["final"] = {
        "along_m": _r(log["x_m"][-1], 3),
        "across_m": _r(log["y_m"][-1], 3),
        "height_m": _r(log["height_m"][-1], 3),
        "groundspeed_mps": _r(math.hypot(log["vx_mps"][-1], log["vy_mps"][-1]), 3),
    }
    out["wind"] = {"crosswind_mps": _r(sc.crosswind_mps, 3), "headwind_mps": _r(sc.headwind_mps, 3), "turbulence": sc.wind.turbulence}
    out["scenario_settings"] = sc.to_dict()
    return out


def format_summary(s: dict[str, Any]) -> str:
    """A few human lines for the terminal."""
    lines = [f"{s['scenario']} (seed {s['seed']}): {s['outcome'].upper()} after {s['flight_time_s']:.1f} s - {s['reason']}"]
    td = s.get("touchdown")
    if td:
        lines.append(
            f"  touchdown {td['along_m']:+.2f} m along, {td['across_m']:+.2f} m across the aim point; "
            f"sink {td['sink_rate_mps']:.2f} m/s, ground speed {td['groundspeed_mps']:.1f} m/s, "
            f"pitch {td['pitch_deg']:+.1f} deg, roll {td['roll_deg']:+.1f} deg"
        )
    else:
        lines.append("  no touchdown")
    return "\n".join(lines)


def plot_approach(sim: Simulation, path: Path) -> None:
    """PNG of the approach: height and lateral track against the glide path and
    centre line, airspeed, attitude and controls, against distance or time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = sim.scenario
    log = sim.logged()
    t, x = log["t_s"], log["x_m"]
    gp = math.radians(sc.approach.glide_path_deg)
    td = sim.touchdown()
    fig, axes = plt.subplots(3, 2, figsize=(13, 10), constrained_layout=True)
    fig.suptitle(f"landsim run: {sc.name}, seed {sim.seed} - {sim.outcome.value} ({sim.reason})")

    ax = axes[0, 0]
    xs = np.linspace(min(x.min(), -10.0), 0.0, 50)
    ax.plot(xs, -xs * math.tan(gp), "k--", lw=1, label=f"{sc.approach.glide_path_deg:g} deg glide path to aim point")
    ax.plot(x, log["height_m"], "C0", label="CG height")
    ax.axvspan(sim.threshold_x_m, sim.runway_end_x_m, color="0.85", label="runway")
    if td is not None:
        ax.plot(td.pos_W_m[0], -td.pos_W_m[2], "rv", label="touchdown")
    ax.set(xlabel="distance along runway from aim point [m]", ylabel="height [m]", title="vertical path")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[0, 1]
    half = sc.runway.width_m / 2
    ax.fill_between([sim.threshold_x_m, sim.runway_end_x_m], -half, half, color="0.85", label="runway")
    ax.axhline(0.0, color="k", ls="--", lw=1, label="centre line")
    ax.plot(x, log["y_m"], "C1", label="track")
    if td is not None:
        ax.plot(td.pos_W_m[0], td.pos_W_m[1], "rv", label="touchdown")
    ax.set(xlabel="distance along runway from aim point [m]", ylabel="right of centre line [m]", title="lateral track")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[1, 0]
    h_ref = np.maximum(-x * math.tan(gp), 0.0)
    ax.plot(t, log["height_m"] - h_ref, label="height above glide path [m]")
    ax.plot(t, log["y_m"], label="right of centre line [m]")
    ax.set(xlabel="time [s]", title="path deviations")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[1, 1]
    ax.plot(t, log["airspeed_mps"], label="airspeed")
    ax.plot(t, np.hypot(log["vx_mps"], log["vy_mps"]), label="ground speed")
    ax.plot(t, log["vz_mps"], label="sink rate")
    ax.axhline(sc.approach.airspeed_mps, color="k", ls=":", lw=1, label="commanded airspeed")
    ax.set(xlabel="time [s]", ylabel="[m/s]", title="speeds")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[2, 0]
    for name, label in (("roll_rad", "roll"), ("pitch_rad", "pitch"), ("yaw_rad", "yaw (from runway axis)")):
        ax.plot(t, np.degrees(log[name]), label=label)
    ax.plot(t, np.degrees(log["alpha_rad"]), ":", label="angle of attack")
    ax.set(xlabel="time [s]", ylabel="[deg]", title="attitude")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = axes[2, 1]
    for name in ("elevator", "aileron", "rudder", "throttle"):
        ax.plot(t, log[name], label=name)
    ax.set(xlabel="time [s]", ylabel="normalised", ylim=(-1.05, 1.05), title="controls (throttle < 0: brakes)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for row in axes[1:]:
        for a in row:
            if td is not None:
                a.axvline(td.t_s, color="r", lw=0.8, alpha=0.6)

    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    write_atomic(Path(path), buf.getvalue())


class FrameSaver:
    """Keeps a few rendered camera frames of a run and writes them out.

    Frames are picked as the camera's slant range to the target first drops
    below each of ``ranges_m``; each is saved as ``frames/frame_<range>m.png``
    with its camera pose and intrinsics in ``frames/index.json``, and a contact
    sheet ``camera.png`` shows them with the target outline and marker centres
    projected from the true geometry (red) for checking. With ``video_path``
    every rendered frame also goes into an MP4 (written to a temporary file,
    renamed at the end).
    """

    def __init__(self, *, target, ranges_m=(150.0, 110.0, 80.0, 55.0, 35.0, 20.0), video_path: Path | None = None, fps: float = 20.0):
        self.target = target
        self._pending = sorted(ranges_m, reverse=True)
        self.saved: list[tuple[float, Any]] = []
        self._video_path = Path(video_path) if video_path is not None else None
        self._video_tmp: Path | None = None
        self._writer = None
        self._fps = fps
        self.n_rendered = 0

    def __call__(self, frame) -> None:
        if frame.image is None:
            return
        self.n_rendered += 1
        if self._video_path is not None:
            self._write_video(frame.image)
        while self._pending and frame.slant_range_m <= self._pending[0]:
            nominal = self._pending.pop(0)
            if not self.saved or self.saved[-1][1] is not frame:
                self.saved.append((nominal, frame))

    def _write_video(self, image: np.ndarray) -> None:
        import cv2

        if self._writer is None:
            self._video_ctx = atomic_path(self._video_path)
            self._video_tmp = self._video_ctx.__enter__()
            h, w = image.shape[:2]
            self._writer = cv2.VideoWriter(str(self._video_tmp), cv2.VideoWriter_fourcc(*"mp4v"), self._fps, (w, h))
            if not self._writer.isOpened():
                raise RuntimeError("OpenCV cannot write MP4 video here (no mp4v encoder)")
        self._writer.write(image[:, :, ::-1])

    def finish(self, out_dir: Path) -> list[Path]:
        """Write the kept frames, their index and the contact sheet; close the video."""
        written = []
        if self._writer is not None:
            self._writer.release()
            self._video_ctx.__exit__(None, None, None)  # rename the finished video into place
            written.append(self._video_path)
        if not self.saved:
            return written
        import cv2

        frames_dir = Path(out_dir) / "frames"
        frames_dir.mkdir(parents=True, exist_ok=True)
        index = []
        for nominal, f in self.saved:
            name = f"frame_{int(nominal):03d}m.png"
            ok, png = cv2.imencode(".png", f.image[:, :, ::-1])
            write_atomic(frames_dir / name, png.tobytes())
            written.append(frames_dir / name)
            index.append(
                {
                    "file": name,
                    "t_s": _r(f.t_s, 4),
                    "slant_range_m": _r(f.slant_range_m, 3),
                    "focal_mm": _r(f.focal_mm, 4),
                    "K": f.intrinsics.K.tolist(),
                    "R_WC": f.pose.R_WC.tolist(),
                    "p_W_camera_m": f.pose.p_W_m.tolist(),
                    "pan_deg": _r(math.degrees(f.pan_rad), 4),
                    "tilt_deg": _r(math.degrees(f.tilt_rad), 4),
                }
            )
        write_json(frames_dir / "index.json", {"target": self.target.name, "frames": index})
        self._contact_sheet(Path(out_dir) / "camera.png")
        written.append(Path(out_dir) / "camera.png")
        return written

    def _contact_sheet(self, path: Path) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from landsim.sensing.camera import project_points

        n = len(self.saved)
        cols = min(3, n)
        rows = (n + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.2 * rows), squeeze=False, constrained_layout=True)
        for ax in axes.ravel():
            ax.axis("off")
        outline = np.vstack([self.target.outline_W_m, self.target.outline_W_m[:1]])
        for ax, (nominal, f) in zip(axes.ravel(), self.saved):
            ax.imshow(f.image)
            uv = project_points(outline, pose=f.pose, intrinsics=f.intrinsics)
            ax.plot(uv[:, 0], uv[:, 1], "r-", lw=0.8)
            c = project_points(self.target.marker_centres_W_m, pose=f.pose, intrinsics=f.intrinsics)
            ax.plot(c[:, 0], c[:, 1], "r+", ms=5, mew=0.8)
            ax.set_title(f"t = {f.t_s:.2f} s, {f.slant_range_m:.0f} m, f = {f.focal_mm:.0f} mm", fontsize=9)
            ax.set_xlim(0, f.intrinsics.width_px)
            ax.set_ylim(f.intrinsics.height_px, 0)
        fig.suptitle("camera frames; red: target outline and marker centres projected from the true geometry", fontsize=10)
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=80)
        plt.close(fig)
        write_atomic(path, buf.getvalue())


def _monitor(m) -> dict[str, Any]:
    """The consistency monitor (:class:`landsim.nav.evaluation.ConsistencyMonitor`) as plain data."""
    return {
        "steps": m.steps,
        "within_3_sigma_fraction": _r(m.fraction_within_3_sigma, 4),
        "attitude_error_max_deg": _r(m.max_error_deg, 4),
        "attitude_error_max_t_s": _r(m.max_error_t_s, 3),
        "attitude_error_max_vision_deg": _r(m.max_error_vision_deg, 4),
        "attitude_error_max_vision_t_s": _r(m.max_error_vision_t_s, 3),
        "normalised_error_max": _r(m.max_normalised, 2),
        "normalised_error_max_t_s": _r(m.max_normalised_t_s, 3),
    }


def estimation_report(sim: Simulation) -> dict[str, Any] | None:
    """Errors of vision alone, IMU dead reckoning alone and the fused estimate in the vision phase.

    Per vision fix: the fix against the truth when its image was taken; the
    fused and dead-reckoning estimates against the truth when the fix was
    delivered (one camera latency later). Statistics start at the first
    accepted fix (before it the filter is still acquiring the vision
    solution: ``acquisition`` says how long that took). Attitude errors are
    given per Euler angle (deg); consistency as the mean NEES of the fused
    attitude (3 dof) and of the full 15-state error, and the mean NIS of the
    vision updates (6 dof), each beside its two-sided 95 % interval.

    Reads the Simulation's public navigation objects: the per-fix records of
    its evaluator (``sim.evaluator.fixes``), and the navigator's counts,
    events and filter statistics.
    """
    nv, ev = sim.navigator, sim.evaluator
    if nv is None or ev is None:
        return None
    from landsim.frames import wrap_pi
    from landsim.nav.evaluation import chi2_interval, nees

    fixes = ev.fixes
    first = next((i for i, f in enumerate(fixes) if f.accepted), None)
    out: dict[str, Any] = {
        "vision_fixes": len(fixes),
        "vision_fixes_accepted": int(sum(f.accepted for f in fixes)),
        "vision_failures": nv.vision_failures,
        "gate": {k: {"accepted": c.accepted, "rejected": c.rejected, "too_old": c.too_old, "recoveries": c.recoveries}
                 for k, c in nv.filter.counts().items()},
        "events": [{"t_s": _r(e.t_s, 3), "text": e.text} for e in nv.events],
        "wrong_fixes": {"injected": len(nv.wrong_fix_times), "accepted": nv.wrong_fixes_accepted},
        "repeated_frames": nv.repeated_frames,
        "monitor": _monitor(ev.monitor),
    }
    if first is None:
        return out
    F = fixes[first:]
    out["acquisition"] = {"first_fix_s": _r(fixes[0].t_s, 3), "first_accepted_s": _r(F[0].t_s, 3), "rejected_before": first}

    def stats(err_deg: np.ndarray) -> dict[str, Any]:
        names = ("yaw", "pitch", "roll")
        return {
            n: {"rms_deg": _r(float(np.sqrt(np.mean(err_deg[:, i] ** 2))), 5), "max_deg": _r(float(np.max(np.abs(err_deg[:, i]))), 5)}
            for i, n in enumerate(names)
        }

    def euler_err(a, b) -> np.ndarray:
        return np.degrees(wrap_pi(np.array(a) - np.array(b)))

    vision = np.array([euler_err(f.vision_euler_rad, f.truth_euler_rad) for f in F])
    fused = np.array([euler_err(f.fused_euler_rad, f.truth_now_euler_rad) for f in F])
    dr = np.array([euler_err(f.dead_reckoning_euler_rad, f.truth_now_euler_rad) for f in F])
    out["attitude_error"] = {"vision": stats(vision), "imu_dead_reckoning": stats(dr), "fused": stats(fused)}
    pv = np.array([f.vision_pos_W_m - f.truth_pos_W_m for f in F])
    pf = np.array([f.fused_pos_W_m - f.truth_now_pos_W_m for f in F])
    out["position_error_rms_m"] = {
        "vision": [_r(v, 4) for v in np.sqrt(np.mean(pv**2, axis=0))],
        "fused": [_r(v, 4) for v in np.sqrt(np.mean(pf**2, axis=0))],
    }
    n = len(F)
    nees_att = float(np.mean([nees(f.fused_err[:3], f.fused_cov[:3, :3]) for f in F]))
    nees_all = float(np.mean([nees(f.fused_err, f.fused_cov) for f in F]))
    nis = nv.filter.nis_values("pose", accepted_only=False)
    out["consistency"] = {
        "nees_attitude_mean": _r(nees_att, 3),
        "nees_attitude_95": [_r(v, 3) for v in chi2_interval(3, n_samples=n)],
        "nees_full_mean": _r(nees_all, 3),
        "nees_full_95": [_r(v, 3) for v in chi2_interval(15, n_samples=n)],
        "nis_vision_mean": _r(float(np.mean(nis)), 3) if len(nis) else None,
        "nis_vision_95": [_r(v, 3) for v in chi2_interval(6, n_samples=max(len(nis), 1))],
        "note": "successive fixes are correlated through the filter, so the intervals (for independent samples) are tighter than they should be",
    }
    return out


def format_estimation(e: dict[str, Any] | None) -> str:
    """Terminal lines for :func:`estimation_report`."""
    if not e or "attitude_error" not in e:
        return "  estimation: no accepted vision fix" if e is not None else ""
    a = e["attitude_error"]
    lines = [f"  vision phase: {e['vision_fixes_accepted']}/{e['vision_fixes']} fixes accepted "
             f"(first at {e['acquisition']['first_accepted_s']:.2f} s); attitude error RMS (max), deg:"]
    for src in ("vision", "imu_dead_reckoning", "fused"):
        parts = [f"{ang} {a[src][ang]['rms_deg']:.4f} ({a[src][ang]['max_deg']:.4f})" for ang in ("roll", "pitch", "yaw")]
        lines.append(f"    {src:<19} " + ", ".join(parts))
    c = e["consistency"]
    lines.append(f"    NEES attitude {c['nees_attitude_mean']:.2f} (95 %: {c['nees_attitude_95'][0]:.2f}-{c['nees_attitude_95'][1]:.2f}), "
                 f"full {c['nees_full_mean']:.2f} ({c['nees_full_95'][0]:.2f}-{c['nees_full_95'][1]:.2f}), "
                 f"NIS vision {c['nis_vision_mean']:.2f} ({c['nis_vision_95'][0]:.2f}-{c['nis_vision_95'][1]:.2f})")
    return "\n".join(lines)
