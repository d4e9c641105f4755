"""``--resume`` resumes what was run: the run's own resolved configuration is the truth.

Every study verb (``run``, ``optimise``, ``study``) writes ``out/run.json`` (verb,
preset, configuration file, executor, the exact command that continues it) and
``out/config.resolved.toml``. On ``--resume``:

- flags not given are taken from ``run.json`` (so ``cyclopt run --resume --out
  DIR`` continues a ``--quick`` run as a quick run);
- flags given must describe the same study: a configuration that differs from
  the resolved one is refused, naming the keys that differ;
- a finished run is left as it is (nothing is recomputed or rewritten);
- a folder with nothing to resume (missing, empty, no ``run.json``) is an error naming it (exit 2),
  not a fresh run.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

__all__ = ["Settled", "settle", "resume_hint", "config_differences"]

#: Keys that do not change a result (how many local processes evaluate it).
_NEUTRAL = {("optimiser", "workers")}


def config_differences(a: dict[str, Any], b: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[str]:
    """Dotted keys whose values differ between two configuration dicts (result-neutral keys ignored)."""
    out = []
    for k in sorted(set(a) | set(b)):
        key = (*prefix, k)
        if key in _NEUTRAL:
            continue
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_differences(va, vb, key)
        elif va != vb:
            out.append(".".join(key) + f" ({va!r} in the run, {vb!r} now)")
    return out


def resume_hint(verb: str, out: Path, *, preset: str | None, config: Path | str | None,
                dask: str | None, default_preset: str) -> str:
    """The exact command line that continues a run."""
    words = ["cyclopt", verb]
    if verb == "optimise":
        words.append(str(config))
        if preset and preset != default_preset:
            words += ["--preset", preset]
    else:
        if config:
            words += (["--config", str(config)] if verb == "run" else [str(config)])
        if preset and preset != default_preset:
            words.append("--quick")
    words += ["--resume", "--out", str(out)]
    if dask:
        words += ["--dask", dask]
    return " ".join(shlex.quote(w) for w in words)


@dataclass
class Settled:
    """What to run: the configuration, the preset and executor it was run with, the resume command."""

    cfg: Any
    preset: str
    config: str | None
    dask: str | None
    hint: str
    finished: bool = False

    def manifest(self, verb: str) -> dict[str, Any]:
        return {"verb": verb, "preset": self.preset, "config": self.config, "dask": self.dask}

    def results(self, out: Path, *, resume: bool, noun: str, run: Callable[[], Any]) -> Any:
        """``run()``'s results, or, when ``--resume`` finds the ``noun`` (run, study) finished,
        the stored ``out/results.json`` untouched (said on the console)."""
        if resume and self.finished:
            import os

            import typer

            from ..report.schema import ResultsError, load_results

            path = out / "results.json"
            try:
                results = load_results(path)
            except ResultsError as exc:
                # The run's pieces are in checkpoints/ (or are recomputed): rebuild results.json from
                # them rather than refuse; the damaged file is kept beside it, nothing is lost.
                if path.exists():
                    os.replace(path, path.with_name(path.name + ".damaged"))
                    why = f"damaged ({exc}); kept as {path.name}.damaged"
                else:
                    why = "missing"
                typer.echo(f"note: {path}: {why}; this {noun} finished earlier, so its results are rebuilt "
                           "from its checkpoints (cases without one are recomputed)", err=True)
                return run()
            typer.echo(f"{out}: this {noun} finished earlier; nothing to resume (results left as they are)")
            return results
        return run()


def settle(verb: str, out: Path, *, resume: bool, preset: str | None, config: Path | None, dask: str | None,
           default_preset: str, build: Callable[[str, Path | None], Any], load_resolved: Callable[[Path], Any]
           ) -> Settled:
    """Decide the configuration of a run or a resume (see the module docstring).

    Parameters
    ----------
    build : callable
        ``build(preset, config_path_or_None)`` → the configuration the flags describe.
    load_resolved : callable
        Reads ``out/config.resolved.toml``.
    """
    from ..study.config import ConfigError
    from ..study.outdir import read_manifest

    manifest = read_manifest(out) if resume else None
    if resume and manifest is None:
        # a missing, empty or foreign folder: refuse rather than start a fresh (full) run the user did not ask for
        what = "does not exist" if not Path(out).exists() else "holds no run (no run.json)"
        raise ConfigError(f"--resume: {out} {what}, so there is nothing to resume; start the run without --resume "
                          f"(check --out)")
    if manifest is None:
        p = preset or default_preset
        cfg = build(p, config)
        cfg_path = None if config is None else str(Path(config).resolve())
        return Settled(cfg, p, cfg_path, dask, resume_hint(verb, out, preset=p, config=config, dask=dask,
                                                           default_preset=default_preset))
    if manifest.get("verb") != verb:
        raise ConfigError(f"{out} holds a `cyclopt {manifest.get('verb')}` run; continue it with "
                          f"`{manifest.get('resume')}`")
    resolved_path = out / "config.resolved.toml"
    if not resolved_path.exists():
        raise ConfigError(f"{resolved_path}: missing, so the run cannot be resumed exactly; start afresh with --force")
    resolved = load_resolved(resolved_path)
    p = preset or manifest.get("preset") or default_preset
    cfg_file = config if config is not None else manifest.get("config")
    if preset is not None or config is not None:
        wanted = build(p, None if cfg_file is None else Path(cfg_file))
        diff = config_differences(resolved.model_dump(), wanted.model_dump())
        if diff:
            raise ConfigError(
                f"--resume: the flags describe another study than the one in {out} "
                f"(started as `{manifest.get('resume')}`): " + "; ".join(diff[:8])
                + (f"; and {len(diff) - 8} more" if len(diff) > 8 else "")
                + f". Continue it with `{manifest.get('resume')}`, or start afresh with --force")
    run_dask = dask if dask is not None else manifest.get("dask")
    hint = resume_hint(verb, out, preset=p, config=cfg_file, dask=run_dask, default_preset=default_preset)
    return Settled(resolved, p, manifest.get("config"), run_dask, hint, finished=bool(manifest.get("finished")))
