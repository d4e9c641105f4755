"""The view's web app (Starlette): its own few assets and a JSON API over one :class:`ViewSession`.

Routes (``GET`` unless marked; bodies and answers are strict JSON, :mod:`cyclopt._json`):

======================  ==========================================================================
``/``                   the page (``assets/index.html``)
``/assets/NAME``        ``view.js``, ``view.css``, ``plotly.min.js`` (the ``plotly`` package's copy): a
                        fixed list, nothing else is served (no folder is mounted)
``/api/health``         ``{"ok": true}``: the server is up (tests poll it)
``/api/task``           the task for the scene, the slider's time base, where it came from
``/api/state``          the design, its fields with bounds, the live numbers (coverage, misses, area,
                        constraints)
``/api/details``        the binding tendon pairs, the manufacturing rules, both hands' collisions
                        (slower: asked for when the edits pause)
``/api/pose?k=K``       the scene at synchronised sample K, and each hand's tension profile there
POST ``/api/edit``      ``{"hand", "changes": {key: value}, "preview": false}`` → the new state; a
                        refused value → 422 ``{"error", "key"}`` naming the field and its bound
POST ``/api/undo``,     history
``/api/redo``
POST ``/api/reset``     ``{"hand"}``: the standard configuration
POST ``/api/save``      ``{"path"}`` (optional): write the design JSON → ``{"path", "json"}``
POST ``/api/export``    ``cyclopt export`` of the design → the files (each downloadable from ``/api/files``)
``/api/files/N/NAME``   a file the N-th export wrote (only those)
POST ``/api/optimise``  ``{"hand", "max_evals"}``: start "optimise from here"; ``GET`` its status
POST ``/api/optimise/cancel``, ``/api/optimise/take`` (commit the best design so far)
======================  ==========================================================================

Only the host names of the bound address are accepted (``Host`` header: no DNS rebinding), and a
``POST`` must carry ``Content-Type: application/json`` (a page of another origin cannot send that
without a CORS preflight, which this server never grants): another site cannot drive it.
"""

from __future__ import annotations

import threading
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from .. import _json as strict_json
from .fields import FieldError
from .optimise import OptimiseJob
from .session import ViewSession

__all__ = ["create_app", "ASSETS", "plotly_js"]

#: name → media type of the assets the page needs; nothing else under /assets is served.
ASSETS = {"view.js": "text/javascript", "view.css": "text/css", "plotly.min.js": "text/javascript"}


def plotly_js() -> Path:
    """The plotly.js bundle the ``plotly`` Python package ships (the report's; no CDN)."""
    import plotly

    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the plotly package has no plotly.min.js (install the 'report' extra)")
    return path


def _asset_bytes(name: str) -> bytes:
    if name == "plotly.min.js":
        return plotly_js().read_bytes()
    return resources.files("cyclopt.view").joinpath("assets", name).read_bytes()


def _named_errors() -> tuple[type[BaseException], ...]:
    from ..design import DesignError
    from ..export.options import ExportError
    from ..study.config import ConfigError

    return (FieldError, DesignError, ExportError, ConfigError)


def create_app(session: ViewSession, *, allowed_hosts: list[str], export_dir: Path):
    """The Starlette app serving ``session``; ``allowed_hosts`` the Host names accepted, exports under ``export_dir``."""
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.middleware.trustedhost import TrustedHostMiddleware
    from starlette.requests import Request
    from starlette.responses import FileResponse, Response
    from starlette.routing import Route

    named = _named_errors()
    jobs: dict[str, OptimiseJob] = {}
    exports: dict[int, dict[str, Path]] = {}
    export_lock = threading.Lock()

    def reply(obj: Any, status: int = 200) -> Response:
        return Response(strict_json.dumps(obj), status_code=status, media_type="application/json")

    def guarded(fn: Callable[..., Any]) -> Callable[..., Any]:
        """Run ``fn(request, body)`` in a worker thread (the kernels are blocking); named errors → 422."""
        from starlette.concurrency import run_in_threadpool

        async def endpoint(request: Request) -> Response:
            body: dict[str, Any] = {}
            if request.method == "POST":
                if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
                    return reply({"error": "a POST must be application/json"}, 415)
                raw = await request.body()
                if raw:
                    try:
                        body = strict_json.loads_strict(raw)
                    except ValueError as exc:
                        return reply({"error": f"the request body is not JSON: {exc}"}, 400)
                    if not isinstance(body, dict):
                        return reply({"error": "the request body must be a JSON object"}, 400)
            try:
                return reply(await run_in_threadpool(fn, request, body))
            except named as exc:
                return reply({"error": str(exc), "key": getattr(exc, "key", None)}, 422)

        return endpoint

    async def index(request: Request) -> Response:
        return Response(_asset_bytes("index.html"), media_type="text/html; charset=utf-8",
                        headers={"Cache-Control": "no-store"})

    async def asset(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in ASSETS:
            return Response("not found", status_code=404, media_type="text/plain")
        return Response(_asset_bytes(name), media_type=ASSETS[name])

    async def favicon(request: Request) -> Response:
        return Response(status_code=204)  # no icon: answered, so the browser logs no failed request

    def health(request, body):
        return {"ok": True}

    def task(request, body):
        return session.task()

    def state(request, body):
        with session.lock:
            return session.state()

    def details(request, body):
        with session.lock:  # a snapshot: edits go on while the slow numbers are computed (the models are pure)
            design = dict(session.design)
        return session.details(design)

    def pose(request, body):
        raw = request.query_params.get("k", "0")
        try:
            k = int(raw)
        except ValueError:
            raise FieldError("sample", f"expected a whole number, got {raw!r}") from None
        with session.lock:
            return session.pose(k)

    def edit(request, body):
        changes = body.get("changes")
        if not isinstance(changes, dict):
            raise FieldError("changes", "expected an object of field → value")
        if body.get("preview"):
            return session.preview(body.get("hand"), changes)
        return session.edit(body.get("hand"), changes)

    def undo(request, body):
        return session.undo()

    def redo(request, body):
        return session.redo()

    def reset(request, body):
        return session.reset_to_standard(body.get("hand"))

    def save(request, body):
        path = body.get("path")
        if path is not None and not isinstance(path, str):
            raise FieldError("path", "expected a file name")
        with session.lock:
            return session.save(path or None)

    def export(request, body):
        with export_lock:
            n = len(exports) + 1
            out = export_dir / f"export-{n}"
            with session.lock:
                res = session.export(out)
            exports[n] = {Path(p).name: Path(p) for p in res["files"].values()}
            res["urls"] = {k: f"/api/files/{n}/{Path(p).name}" for k, p in res["files"].items()}
            return res

    async def files(request: Request) -> Response:
        try:
            n = int(request.path_params["n"])
        except ValueError:
            return Response("not found", status_code=404, media_type="text/plain")
        path = exports.get(n, {}).get(request.path_params["name"])
        if path is None or not path.is_file():
            return Response("not found", status_code=404, media_type="text/plain")
        return FileResponse(path, filename=path.name)

    def optimise_start(request, body):
        hand = session.resolve_hand(body.get("hand"))
        raw = body.get("max_evals", 2000)
        if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
            raise FieldError("max_evals", f"expected a whole number, got {raw!r}")
        try:
            n = int(raw)
        except ValueError:
            raise FieldError("max_evals", f"expected a whole number, got {raw!r}") from None
        if not 10 <= n <= 100_000:
            raise FieldError("max_evals", f"evaluations = {n} is outside its bounds [10, 100000]")
        if any(j.running for j in jobs.values()):
            raise FieldError("optimise", "an optimisation is running: cancel it first")
        if session.source.optimiser is None:
            raise FieldError("optimise", "no optimiser for this task")
        from ..study.build import rng_seed_for

        with session.lock:
            design = session.design[hand]
        problem, x0, cfg, label = session.source.optimiser(hand, design)
        model = session.models[hand]
        job = OptimiseJob(problem, x0, cfg=cfg, max_evals=n, seed=rng_seed_for(cfg.optimiser.seed, label), label=label,
                          evaluate_full=lambda d: model.evaluate(d, rules=False), hand=hand)
        jobs["current"] = job.start()
        return job.status()

    def optimise_status(request, body):
        job = jobs.get("current")
        return {"state": "none"} if job is None else job.status()

    def optimise_cancel(request, body):
        job = jobs.get("current")
        if job is None:
            raise FieldError("optimise", "no optimisation to cancel")
        job.cancel()
        return job.status()

    def optimise_take(request, body):
        job = jobs.get("current")
        if job is None:
            raise FieldError("optimise", "no optimisation has run")
        return session.set_design({job.hand or session.hands[0]: job.best_design})

    routes = [
        Route("/", index),
        Route("/assets/{name}", asset),
        Route("/favicon.ico", favicon),
        Route("/api/health", guarded(health)),
        Route("/api/task", guarded(task)),
        Route("/api/state", guarded(state)),
        Route("/api/details", guarded(details)),
        Route("/api/pose", guarded(pose)),
        Route("/api/edit", guarded(edit), methods=["POST"]),
        Route("/api/undo", guarded(undo), methods=["POST"]),
        Route("/api/redo", guarded(redo), methods=["POST"]),
        Route("/api/reset", guarded(reset), methods=["POST"]),
        Route("/api/save", guarded(save), methods=["POST"]),
        Route("/api/export", guarded(export), methods=["POST"]),
        Route("/api/files/{n}/{name}", files),
        Route("/api/optimise", guarded(optimise_start), methods=["POST"]),
        Route("/api/optimise", guarded(optimise_status), methods=["GET"]),
        Route("/api/optimise/cancel", guarded(optimise_cancel), methods=["POST"]),
        Route("/api/optimise/take", guarded(optimise_take), methods=["POST"]),
    ]
    app = Starlette(routes=routes, middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts)])
    app.state.jobs = jobs
    return app
