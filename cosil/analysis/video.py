"""Videos of a design's policy: roll it out in the design's env and write MP4 (GIF fallback)."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cosil.runs.atomic import RunDirError, describe_os_error

__all__ = [
    "VIDEO_SIZE",
    "Policy",
    "frame_stride",
    "record_video",
    "rollout_frames",
    "write_video",
]

#: A deterministic policy: observation -> action.
Policy = Callable[[np.ndarray], np.ndarray]


_DISK_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EIO)
_MIN_FREE = 1 << 20  # below this a failed write is taken for a full disk

#: Default video frame size: 16:9, large enough to see a limb's length.
VIDEO_SIZE = (640, 360)


def frame_stride(dt: float, target_fps: float = 30.0) -> int:
    """Env steps between two video frames: round(1 / (target_fps dt)), at least 1, so the clip
    plays in real time at 1 / (stride dt) frames a second, near ``target_fps`` (HalfCheetah's
    20 Hz env gives every step at 20 fps; Walker's 125 Hz every 4th step at 31.25 fps)."""
    return max(1, round(1.0 / (target_fps * dt)))


def rollout_frames(
    robot: str,
    design: Sequence[float] | NDArray[np.floating],
    policy: Policy,
    *,
    steps: int | None = None,
    target_fps: float = 30.0,
    width: int = VIDEO_SIZE[0],
    height: int = VIDEO_SIZE[1],
    seed: int = 0,
    camera_scale: float | None = None,
    shadows: bool = False,
) -> tuple[list[NDArray[np.uint8]], float]:
    """Frames of ``policy`` driving ``robot`` with ``design`` for ``steps`` env steps (default:
    10 s of simulated time), and the real-time frame rate of those frames.

    Every :func:`frame_stride`-th step is rendered (rendering each of Walker's 125 steps a
    second would cost 4x more for no visible gain), from the robot's fixed camera following the
    torso. An episode that ends early (a fall, an instability) restarts from a new reset so the
    clip keeps its length. Raises ``RenderingUnavailable`` without GL.
    """
    import cosil.envs

    env = cosil.envs.make(robot, render_mode="rgb_array", width=width, height=height)
    base = env.unwrapped
    every = frame_stride(float(base.dt), target_fps)
    if steps is None:
        steps = round(10.0 / float(base.dt))
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        env.close()
        raise ValueError(f"steps = {steps!r}; allowed: an integer >= 1")
    most = _most_frames(width, height) * every
    if steps > most:
        env.close()
        raise ValueError(
            f"steps = {steps}; allowed here: at most {most} (the frames of {width}x{height} "
            "are held in memory until written, and half this machine's memory holds that many)"
        )
    base.camera_scale = camera_scale
    options = {"design": np.asarray(design, dtype=np.float64)}
    low, high = env.action_space.low, env.action_space.high
    frames: list[NDArray[np.uint8]] = []
    try:
        obs, _ = env.reset(seed=seed, options=options)
        episode = 0
        for t in range(steps):
            if t % every == 0:
                frames.append(_render(env, shadows))
            action = np.asarray(policy(obs), dtype=np.float64)
            if action.shape != low.shape:
                raise ValueError(
                    f"the policy gives {action.shape} actions; {robot} takes {low.shape}: "
                    "it is not this robot's policy"
                )
            action = np.clip(action, low, high)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                episode += 1
                obs, _ = env.reset(seed=seed + episode, options=options)
    finally:
        env.close()
    return frames, 1.0 / (every * float(base.dt))


def _most_frames(width: int, height: int) -> int:
    """Frames of that size that half this machine's memory holds."""
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return max(1, memory // 2 // (width * height * 3))


def _render(env, shadows: bool) -> NDArray[np.uint8]:
    frame = env.render()
    if not shadows:
        # Shadows and reflections cost ~4x per frame on a software (llvmpipe) renderer and add
        # little to a gait video; the flags live on the scene, which mujoco keeps between frames.
        renderer = env.unwrapped.renderer
        scene = getattr(renderer, "scene", None)
        if scene is not None:
            import mujoco

            if scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]:
                scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
                frame = env.render()
    return np.asarray(frame, dtype=np.uint8)


def _write_mp4(path: Path, frames: Sequence[NDArray[np.uint8]], fps: float) -> None:
    import imageio.v2 as imageio

    # yuv420p + libx264 plays in every browser; frame sizes must then be even, which
    # macro_block_size=2 allows without imageio resizing the frames.
    with warnings.catch_warnings():
        # ffmpeg is started by fork + exec; Python warns about forking a JAX process, but the
        # child runs no Python before exec, so nothing can deadlock.
        warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
        with imageio.get_writer(
            path,
            format="FFMPEG",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=2,
            ffmpeg_log_level="error",
        ) as writer:
            for frame in frames:
                writer.append_data(frame)


def _write_gif(path: Path, frames: Sequence[NDArray[np.uint8]], fps: float) -> None:
    import imageio.v3 as iio

    iio.imwrite(path, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)


def _atomic_media(path: Path, write: Callable[[Path], None]) -> None:
    """Write through ``write`` to a temp file beside ``path`` (same suffix, so the writer picks
    the right format), then rename over ``path``: a reader never sees half a video (an MP4
    whose boxes do not add up, as ffmpeg leaves on a full disk, is a failed write)."""
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        if path.suffix.lower() == ".mp4" and not _complete_mp4(tmp):
            raise RuntimeError(f"ffmpeg wrote an incomplete MP4 {path.name} (no index)")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _complete_mp4(path: Path) -> bool:
    """Whether the file is a whole MP4: its top-level boxes fill it exactly and include the
    media (``mdat``) and the index (``moov``, written last: a cut-off file lacks it)."""
    with open(path, "rb") as f:
        size, pos, kinds = os.fstat(f.fileno()).st_size, 0, set()
        while pos < size:
            f.seek(pos)
            head = f.read(16)
            n = int.from_bytes(head[:4], "big") if len(head) >= 8 else 0
            if n == 1 and len(head) == 16:
                n = int.from_bytes(head[8:16], "big")
            elif n == 0 and len(head) >= 8:
                n = size - pos  # the last box runs to the end of the file
            if n < 8:
                return False
            kinds.add(head[4:8])
            pos += n
    return pos == size and {b"moov", b"mdat"} <= kinds


def _disk_failure(exc: BaseException, path: Path) -> RunDirError | None:
    """The error to raise if writing ``path`` failed for want of space or rights (a GIF would
    fail too, and installing imageio-ffmpeg would not help), with its errno; else None."""
    seen: BaseException | None = exc
    code = None
    while seen is not None and code is None:
        if isinstance(seen, OSError) and seen.errno in _DISK_ERRORS:
            code = seen.errno
        elif "No space left on device" in str(seen):
            code = errno.ENOSPC
        seen = seen.__cause__ or seen.__context__
    if code is None:
        with contextlib.suppress(OSError):
            if shutil.disk_usage(path.parent).free < _MIN_FREE:
                code = errno.ENOSPC
    if code is None:
        return None
    return RunDirError(f"cannot write {path}: {describe_os_error(OSError(code, ''))}", path, code)


def write_video(
    out_path: str | os.PathLike[str],
    frames: Sequence[NDArray[np.uint8]],
    fps: float,
    *,
    gif_fallback: bool = True,
) -> Path:
    """Write ``frames`` as MP4 (H.264) at ``out_path``; if that fails (no ffmpeg, no codec) and
    ``gif_fallback``, write a GIF with the same stem instead. Returns the path written."""
    if not frames:
        raise ValueError("write_video needs at least one frame")
    out = Path(out_path)
    if out.suffix.lower() == ".gif":
        _write_gif_at(out, frames, fps)
        return out
    try:
        _atomic_media(out, lambda p: _write_mp4(p, frames, fps))
        return out
    except Exception as exc:  # noqa: BLE001 - any ffmpeg failure: fall back to GIF
        if (failure := _disk_failure(exc, out)) is not None:
            raise failure from None
        if not gif_fallback:
            raise
        gif = out.with_suffix(".gif")
        warnings.warn(
            f"MP4 writing failed ({type(exc).__name__}: {exc}); writing {gif.name} instead "
            "(install imageio-ffmpeg for MP4)",
            RuntimeWarning,
            stacklevel=2,
        )
        _write_gif_at(gif, frames, fps)
        return gif


def _write_gif_at(path: Path, frames: Sequence[NDArray[np.uint8]], fps: float) -> None:
    try:
        _atomic_media(path, lambda p: _write_gif(p, frames, fps))
    except Exception as exc:  # noqa: BLE001 - a disk's failure is named; the rest propagate
        if (failure := _disk_failure(exc, path)) is not None:
            raise failure from None
        raise


def record_video(
    robot: str,
    design: Sequence[float] | NDArray[np.floating],
    policy: Policy,
    out_path: str | os.PathLike[str],
    *,
    steps: int | None = None,
    fps: float | None = None,
    width: int = VIDEO_SIZE[0],
    height: int = VIDEO_SIZE[1],
    seed: int = 0,
    camera_scale: float | None = None,
    shadows: bool = False,
) -> Path:
    """Record ``policy`` on ``robot`` with ``design`` for ``steps`` env steps (default: 10 s
    simulated) to ``out_path`` (MP4, GIF fallback); returns the path written. ``fps`` defaults
    to real time (about 30 frames a second are rendered, see :func:`frame_stride`)."""
    frames, real_fps = rollout_frames(
        robot,
        design,
        policy,
        steps=steps,
        width=width,
        height=height,
        seed=seed,
        camera_scale=camera_scale,
        shadows=shadows,
    )
    return write_video(out_path, frames, fps or real_fps)
