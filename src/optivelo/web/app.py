"""The web application of ``optivelo serve``: the page and ``POST /api/plan`` (Starlette).

``POST /api/plan`` takes a multipart form:

``course``
    the course file (GPX, FIT, TCX or CSV), at most ``max_upload_bytes``;
``rider``
    the rider file's TOML text (or the file itself);
``target``
    ``"1:05:00"`` (least energy for this time), ``"900kJ"`` (least time for this energy) or ``"fastest"``;
``wind`` (optional)
    ``"5@270"``: m/s (or ``18km/h@270``) from a bearing [deg];
``weather`` and ``start`` (optional, together)
    a saved Open-Meteo forecast (the JSON file, at most ``FORM_ALLOWANCE_BYTES``) and the start of the
    ride, ``YYYY-MM-DDTHH:MM`` in its local time: planned in its wind and air as ``optivelo plan
    --weather FILE --start T`` plans (not with ``wind``; the server fetches no forecast);
``format`` (optional)
    ``json`` (default: the plan JSON of ``optivelo plan --json``), ``fit`` (the FIT
    workout), ``fit-course``, ``gpx``, ``csv``, ``html`` (the report), or ``view``
    (what the page draws, see :func:`~optivelo.web.service.view_dict`);
``resolution``, ``part``, ``laps``, ``flat``, ``ignore_crc``, ``method`` (optional)
    as the options of ``optivelo plan`` (``flat`` and ``ignore_crc`` on for ``1``);
``downloads`` (optional, with ``format=view``)
    ``1`` renders every file of the plan too, kept on the server for download
    under ``/api/files/TOKEN/NAME`` (the last :data:`KEPT_PLANS` plans). They are
    written by the worker after the plan is answered; a download asked for
    before they are written waits for them.
``preview`` (optional, with ``format=json`` or ``view``, without ``downloads``)
    ``1`` asks for a preview, what the page's target-time slider shows while it is dragged:
    re-planned from the last collocation plan of the same course, rider file, wind, method and
    kind of goal (:mod:`~optivelo.engines.collocation.warm`, ``resolve(..., preview=True)``), IPOPT
    stopped at a looser tolerance; a verified plan of the target all the same (``plan.solver.preview``
    is true), without the baselines. Without a warm start it is the full plan.

Answers: 200 with the plan or the file; 400 ``{"error", "key"}`` for bad input (a
course of more than :data:`~optivelo.web.service.MAX_GRID_POINTS` grid points too, key ``resolution``);
413 for an upload over the limit; 422 ``{"error", "limit"}`` for a goal no ride
meets (``limit`` in SI units: the shortest time [s] or least energy [J]) or a
plan the engines cannot make; 504 for a solve cut off after ``max_seconds``;
500 ``{"error"}`` for anything else, its traceback in the server's log only.

Each request's files live in a temporary directory of its own, removed when it
is answered. The course is read in the worker process, under the time limit, like
the solve; one that read in less than :data:`CACHE_READ_SECONDS` is then read
again by the server in the background and kept (by the hash of the file and the
reading options), so that the next request with it (the slider) starts from the
parsed course. An answer the worker made is kept too (:data:`KEPT_ANSWERS`, by the
hash of every field of the request), so that the same request again -- the slider
moved back to a time already planned -- is answered at once with the same
verified plan. The last collocation plans of each course, rider file, wind, method and
kind of goal are kept as warm starts (:data:`KEPT_WARM_STARTS`, :data:`WARM_STARTS_PER_GOAL`,
:mod:`~optivelo.engines.collocation.warm`): a preview (the slider dragged on) is
re-planned from the one whose target is nearest, on its mesh: a verified plan of its own
target; where the warm start gives none, the plan is made cold. Every other plan is made
as ``optivelo plan`` makes it (cold): the same plan, its JSON the command's. The parsed
courses, the answers, the warm starts and the rendered downloads are kept in small
bounded caches; nothing else is shared between requests.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import re
import tempfile
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from functools import partial
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import anyio
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import FormData, UploadFile
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from optivelo import __version__
from optivelo.errors import InputError
from optivelo.io.bundled import BUNDLED_COURSES, bundled_course_path
from optivelo.io.courses import ImportedCourse
from optivelo.ride.plan import Plan
from optivelo.web import service
from optivelo.web.worker import DEFAULT_MAX_SECONDS, FORK_LOCK, Answer, SolveRunner, Staged

if TYPE_CHECKING:  # the collocation package imports CasADi
    from optivelo.engines.collocation.warm import WarmStart

__all__ = [
    "KEPT_ANSWERS",
    "KEPT_COURSES",
    "KEPT_PLANS",
    "KEPT_WARM_STARTS",
    "MAX_UPLOAD_BYTES",
    "WARM_STARTS_PER_GOAL",
    "create_app",
]

MAX_UPLOAD_BYTES = 20 * 1024 * 1024
"""Largest course file accepted [bytes]."""
FORM_ALLOWANCE_BYTES = 1024 * 1024
"""What a request may carry besides the course file: the rider file and the other fields [bytes]."""
KEPT_COURSES = 8
"""How many parsed courses are kept, so that moving the target-time slider does not read the file again."""
CACHE_READ_SECONDS = 10.0
"""A course whose reading took less than this in the worker is read again by the server and kept [s]."""
KEPT_PLANS = 16
"""How many plans' downloads are kept."""
KEPT_ANSWERS = 32
"""How many answers of the worker are kept, so that a request made again is not planned again."""
KEPT_WARM_STARTS = 8
"""For how many courses, rider files, winds, methods and kinds of goal warm starts of the collocation engine are
kept (:mod:`~optivelo.engines.collocation.warm`): the slider's next preview re-plans from one of them."""
WARM_STARTS_PER_GOAL = 4
"""How many warm starts are kept for each (the last plans'): a preview starts from the one whose target is nearest.

A preview far from its warm start costs a mesh repair (measured 2026-12-18 on the 41 km Edge 810 recording,
load 6: from 1:35:00 back to 1:29:00, 30 + 14 iterations where a minute's move took 18-21), and a slider
dragged back and forth comes back near a plan it has passed."""

_DISCONNECT_POLL_S = 0.05
"""How often a request in progress looks whether its client is still there [s].

A preview the slider has moved past is aborted by the page; its worker, still solving, takes a core
from the next preview until it is killed. Measured 2026-12-18 against ``optivelo serve`` (Edge 810
previews cut off by the client after 0.8 s, load 5-6): from the abort to the worker's end 0.34-0.38 s
with this at 0.5 s and the worker runner's poll at 0.2 s, 0.17-0.25 s at 0.05 s both."""

WEATHER_FILE = "weather.json"
"""The name of the uploaded weather file in a request's folder."""

LOG = logging.getLogger("optivelo.web")
_SAFE_NAME = re.compile(r"[^A-Za-z0-9._ -]")


class BoundedCache:
    """A thread-safe mapping that keeps its ``size`` most recently used entries."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._entries: OrderedDict[Any, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Any) -> Any | None:
        """The entry of ``key``, or ``None``."""
        with self._lock:
            if key not in self._entries:
                return None
            self._entries.move_to_end(key)
            return self._entries[key]

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def put(self, key: Any, value: Any) -> None:
        """Keep ``value`` under ``key``, dropping the least recently used entry beyond the size."""
        with self._lock:
            self._entries[key] = value
            self._entries.move_to_end(key)
            while len(self._entries) > self._size:
                self._entries.popitem(last=False)


class Downloads:
    """The files of a plan, written by its worker after the plan was answered (:class:`~optivelo.web.worker.Staged`)."""

    def __init__(self) -> None:
        self.files: dict[str, bytes] | None = None
        self.failure: Answer | None = None
        self._done = threading.Event()

    def settle(self, answer: Answer) -> None:
        """Keep what the worker sent second: ``("ok", files)`` or why there are none."""
        if answer[0] == "ok":
            self.files = answer[1]
        else:
            self.failure = answer
        self._done.set()

    def wait(self, timeout_s: float) -> dict[str, bytes] | None:
        """The files, once written (waiting up to ``timeout_s`` [s]); ``None`` if they could not be."""
        self._done.wait(timeout_s)
        return self.files


@dataclass(frozen=True)
class PlanRequest:
    """The fields of a ``POST /api/plan``, checked."""

    course_name: str
    course_bytes: bytes
    rider_toml: str
    target: str
    wind: str | None
    file_format: str
    method: str
    options: service.CourseOptions
    downloads: bool
    preview: bool = False
    weather: bytes | None = None
    start: str | None = None
    weather_name: str = "the weather file"


@dataclass
class _Server:
    """What the requests share: the solver's processes and the bounded caches."""

    runner: SolveRunner
    courses: BoundedCache
    plans: BoundedCache
    max_upload_bytes: int
    answers: BoundedCache
    warm_starts: BoundedCache


def create_app(
    max_seconds: float = DEFAULT_MAX_SECONDS, max_upload_bytes: int = MAX_UPLOAD_BYTES, max_workers: int | None = None
) -> Starlette:
    """The application: ``GET /``, ``POST /api/plan``, ``GET /api/files/TOKEN/NAME``, ``GET /api/examples/NAME``.

    Parameters
    ----------
    max_seconds : float
        The time budget of one solve [s]; a longer one is cut off (504).
    max_upload_bytes : int
        Largest course file [bytes] (413 beyond).
    max_workers : int, optional
        How many solves run at once; the number of CPUs by default.
    """
    service.warm_up()
    server = _Server(SolveRunner(max_seconds, max_workers), BoundedCache(KEPT_COURSES), BoundedCache(KEPT_PLANS),
                     max_upload_bytes, BoundedCache(KEPT_ANSWERS), BoundedCache(KEPT_WARM_STARTS))  # fmt: skip
    routes = [
        Route("/", _page, methods=["GET"]),
        Route("/api/health", _health, methods=["GET"]),
        Route("/api/plan", partial(_plan, server), methods=["POST"]),
        Route("/api/files/{token}/{name}", partial(_file, server), methods=["GET"]),
        Route("/api/examples/{name}", _example, methods=["GET"]),
    ]
    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        yield
        server.runner.close()  # no worker outlives the server, writing files nobody will fetch

    app = Starlette(
        routes=routes, exception_handlers={HTTPException: _http_error, Exception: _server_error}, lifespan=lifespan
    )
    app.add_middleware(BodyLimit, max_upload_bytes=max_upload_bytes)
    app.state.server = server
    return app


class BodyLimit:
    """Refuse (413) a request larger than a course file of ``max_upload_bytes`` and the form's other fields.

    The size is taken from the Content-Length, or counted as the body arrives.
    """

    def __init__(self, app: ASGIApp, max_upload_bytes: int) -> None:
        self.app = app
        self.max_upload_bytes = max_upload_bytes
        self.max_bytes = max_upload_bytes + FORM_ALLOWANCE_BYTES

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Pass the request on, its body counted."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope["headers"]).get(b"content-length", b"")
        if length.isdigit() and int(length) > self.max_bytes:
            await JSONResponse(_too_large(self.max_upload_bytes), status_code=413)(scope, receive, send)
            return
        received = 0

        async def counted() -> Message:
            nonlocal received
            message = await receive()
            received += len(message.get("body", b""))
            if received > self.max_bytes:
                raise HTTPException(413, _too_large(self.max_upload_bytes)["error"])
            return message

        await self.app(scope, counted, send)


def _too_large(max_bytes: int) -> dict[str, str]:
    return {"error": f"the course file may be at most {max_bytes / 1024 / 1024:.3g} MB; give a smaller one"}


async def _page(request: Request) -> HTMLResponse:
    """The page: one self-contained HTML file."""
    return HTMLResponse(files("optivelo.web").joinpath("static", "index.html").read_text(encoding="utf-8"))


async def _example(request: Request) -> Response:
    """``GET /api/examples/NAME``: a course file bundled with optivelo, for the page's example button."""
    name = request.path_params["name"]
    if name not in BUNDLED_COURSES:
        raise HTTPException(404, f"no bundled course {name!r}; bundled: {', '.join(BUNDLED_COURSES)}")
    return Response(bundled_course_path(name).read_bytes(), media_type="application/octet-stream")


async def _health(request: Request) -> JSONResponse:
    return JSONResponse({"ok": True, "version": __version__})


async def _http_error(request: Request, error: Exception) -> JSONResponse:
    """Errors of the framework (404, 405, a malformed form, 413) as JSON."""
    assert isinstance(error, HTTPException)
    return JSONResponse({"error": error.detail}, status_code=error.status_code)


async def _server_error(request: Request, error: Exception) -> JSONResponse:
    """Anything unforeseen: logged with its traceback, answered without it."""
    LOG.exception("unexpected error on %s %s", request.method, request.url.path, exc_info=error)
    return JSONResponse({"error": "internal error; the server's log has the details"}, status_code=500)


async def _plan(server: _Server, request: Request) -> Response:
    """``POST /api/plan`` (see the module)."""
    try:
        async with request.form(max_files=2, max_fields=20) as form:
            fields = await _read_form(form, server.max_upload_bytes)
    except InputError as error:
        return _input_error(error.field, str(error))
    cancelled = threading.Event()
    async with anyio.create_task_group() as group:
        group.start_soon(_watch_disconnect, request, cancelled)
        response = await run_in_threadpool(_answer, server, fields, cancelled)
        group.cancel_scope.cancel()
    return response


async def _watch_disconnect(request: Request, cancelled: threading.Event) -> None:
    """Set ``cancelled`` when the client goes away (the page's slider moved on), so that its solve is stopped."""
    while not await request.is_disconnected():
        await anyio.sleep(_DISCONNECT_POLL_S)
    cancelled.set()


async def _file(server: _Server, request: Request) -> Response:
    """``GET /api/files/TOKEN/NAME``: a download of a plan made with ``downloads=1``."""
    kept = server.plans.get(request.path_params["token"])
    name = request.path_params["name"]
    formats = {file_format.filename: key for key, file_format in service.FORMATS.items()}
    if kept is None or name not in formats:
        raise HTTPException(404, "no such file: the plan is no longer kept on the server; plan it again")
    files = await run_in_threadpool(kept.wait, server.runner.max_seconds)  # written after the plan was answered
    if files is None:
        LOG.error("the files of a plan were not written: %s", kept.failure)
        raise HTTPException(500, "the files of this plan could not be written; plan it again")
    return _file_response(formats[name], files[formats[name]])


async def _read_form(form: FormData, max_upload_bytes: int) -> PlanRequest:
    """The checked fields of the form."""
    course = form.get("course")
    if not isinstance(course, UploadFile):
        raise InputError("course", "give the course file (GPX, FIT, TCX or CSV) as the multipart field 'course'")
    content = await course.read(max_upload_bytes + 1)
    if len(content) > max_upload_bytes:
        raise HTTPException(413, _too_large(max_upload_bytes)["error"])
    file_format = _text(form, "format") or "json"
    if file_format not in (*service.FORMATS, "view"):
        raise InputError("format", f"must be one of {', '.join((*service.FORMATS, 'view'))}, got {file_format!r}")
    downloads = (_text(form, "downloads") or "") == "1" and file_format == "view"
    return PlanRequest(
        course_name=_SAFE_NAME.sub("_", Path(course.filename or "course").name)[:100],
        course_bytes=content,
        rider_toml=await _rider_text(form),
        target=_text(form, "target") or _missing("target", "give the goal: H:MM:SS, an energy (900kJ) or fastest"),
        wind=_text(form, "wind"),
        file_format=file_format,
        method=_text(form, "method") or "auto",
        options=service.CourseOptions(
            resolution_m=_number(form, "resolution", float, 1.0),
            part=_number(form, "part", int, 1),
            laps=_number(form, "laps", int, 1) or 1,
            flat=_flag(form, "flat"),
            ignore_crc=_flag(form, "ignore_crc"),
        ),
        downloads=downloads,
        preview=(_text(form, "preview") or "") == "1" and file_format in ("json", "view") and not downloads,
        weather=await _weather(form),
        start=_text(form, "start"),
        weather_name=_upload_name(form.get("weather"), "the weather file"),
    )


def _upload_name(value: object, default: str) -> str:
    """The name of an uploaded file, stripped of a path and of characters outside :data:`_SAFE_NAME`."""
    name = value.filename if isinstance(value, UploadFile) else None
    return _SAFE_NAME.sub("_", Path(name).name)[:100] if name else default


async def _weather(form: FormData) -> bytes | None:
    """The weather file's content, given as a file (or its text as a field); ``None`` when absent."""
    value = form.get("weather")
    if isinstance(value, UploadFile):
        content = await value.read(FORM_ALLOWANCE_BYTES + 1)
        if len(content) > FORM_ALLOWANCE_BYTES:
            raise InputError("weather", f"the weather file may be at most {FORM_ALLOWANCE_BYTES // 1024} kB")
        return content or None
    return value.strip().encode("utf-8") if value and value.strip() else None


def _flag(form: FormData, key: str) -> bool:
    """A check box or flag field: on for ``1``, ``true``, ``yes`` or ``on``."""
    return (_text(form, key) or "").lower() in ("1", "true", "yes", "on")


def _text(form: FormData, key: str) -> str | None:
    """A text field, stripped; ``None`` when absent or empty."""
    value = form.get(key)
    if value is None:
        return None
    if not isinstance(value, str):
        raise InputError(key, "must be a text field, not a file")
    return value.strip() or None


def _missing(key: str, message: str) -> NoReturn:
    raise InputError(key, message)


async def _rider_text(form: FormData) -> str:
    """The rider file's text, given as a field or as a file."""
    value = form.get("rider")
    if isinstance(value, UploadFile):
        value = (await value.read(FORM_ALLOWANCE_BYTES)).decode("utf-8", errors="replace")
    if not value or not value.strip():
        raise InputError("rider", "give the rider file's TOML text, with [rider] and [resistance]")
    return value


def _number(form: FormData, key: str, kind: Callable[[str], Any], least: float) -> Any:
    """A number field of at least ``least``, or ``None`` when absent."""
    text = _text(form, key)
    if text is None:
        return None
    try:
        value = kind(text)
    except ValueError:
        raise InputError(key, f"must be a {kind.__name__} number, got {text!r}") from None
    if not value >= least:
        raise InputError(key, f"must be at least {least:g}, got {text!r}")
    return value


def _answer(server: _Server, fields: PlanRequest, cancelled: threading.Event) -> Response:
    """Plan the course in a worker process (read there too unless cached) and answer; cache a course read fast.

    A request made before with every field the same is answered from :data:`KEPT_ANSWERS` without a worker.
    A preview starts from the warm start of its course, rider, wind, method and kind of goal; every plan
    the collocation engine makes (a preview or not) leaves its own there for the next preview.
    """
    key = (hashlib.sha256(fields.course_bytes).hexdigest(), Path(fields.course_name).suffix.lower(), fields.options)
    # every field, the file's name too (the view shows it)
    request_key = (key, fields.course_name, fields.rider_toml, fields.target, fields.wind, fields.method,
                   fields.file_format, fields.downloads, fields.preview, fields.weather, fields.start)  # fmt: skip
    imported = server.courses.get(key)
    goal = service.goal(fields.target)
    # a plan in a forecast is iterated on its passage times: no warm start
    warm_key = None if goal is None or fields.weather else (key, fields.rider_toml, fields.wind, fields.method, goal[0])
    kept_starts: list[tuple[float, WarmStart]] = (server.warm_starts.get(warm_key) if warm_key else None) or []
    with tempfile.TemporaryDirectory(prefix="optivelo-web-") as folder:
        path = _course_file(Path(folder), fields)
        answer = server.answers.get(request_key)
        if answer is None:
            downloads = Downloads() if fields.downloads else None
            later = None if downloads is None else downloads.settle
            warm = _nearest(kept_starts, goal[1]) if fields.preview and goal is not None else None
            answer = server.runner.run(partial(_task, imported, path, fields, warm), cancelled, later)
            if answer[0] == "ok":
                content, _, read_s, kept = answer[1]
                if kept is not None and warm_key is not None and goal is not None:
                    others = [pair for pair in kept_starts if pair[0] != goal[1]]
                    server.warm_starts.put(warm_key, [(goal[1], kept), *others][:WARM_STARTS_PER_GOAL])
                answer = ("ok", (content, downloads, read_s))
                server.answers.put(request_key, answer)
        response = _response(server, fields, answer, path)
    if answer[0] == "ok" and imported is None and server.courses.get(key) is None and answer[1][2] < CACHE_READ_SECONDS:
        threading.Thread(target=_cache_course, args=(server.courses, key, fields), daemon=True).start()
    return response


def _nearest(kept: list[tuple[float, WarmStart]], target: float) -> WarmStart | None:
    """The warm start of the kept ``(target, warm start)`` pairs whose target is nearest ``target`` [s or J]."""
    if not kept:
        return None
    return min(kept, key=lambda pair: abs(pair[0] - target))[1]


def _course_file(folder: Path, fields: PlanRequest) -> Path:
    """The uploaded course written into the request's folder, under a name of the server's choosing.

    The weather file, if any, is written beside it as ``weather.json`` (read by the worker).
    """
    path = folder / f"course{Path(fields.course_name).suffix.lower()}"
    path.write_bytes(fields.course_bytes)
    if fields.weather is not None:
        (folder / WEATHER_FILE).write_bytes(fields.weather)
    return path


def _cache_course(courses: BoundedCache, key: Any, fields: PlanRequest) -> None:
    """Read a course again in the server, now known to read quickly and well, and keep it for the next request."""
    try:
        with tempfile.TemporaryDirectory(prefix="optivelo-web-") as folder, FORK_LOCK:  # no fork while it imports
            courses.put(key, service.import_upload(_course_file(Path(folder), fields), fields.options))
    except Exception:
        LOG.exception("reading %s again for the cache failed", fields.course_name)


def _task(
    imported: ImportedCourse | None, path: Path, fields: PlanRequest, warm: WarmStart | None
) -> tuple[bytes, None, float, WarmStart | None] | Staged:
    """In the worker process: the plan, rendered as asked, the reading time [s] and the plan's warm start.

    The course is read here, under the time limit, unless the server has it already. A preview starts
    from ``warm`` where the collocation engine runs (:func:`~optivelo.engines.dispatch.solve_warm`), and
    the plan's own warm start (``None`` for another engine's) goes back to the server for the next
    preview. The files of ``downloads`` are written after the view is sent (a
    :class:`~optivelo.web.worker.Staged` answer): the page shows the plan without waiting for them
    (the HTML report alone takes seconds).
    """
    from optivelo.engines.collocation.warm import recording

    started = time.perf_counter()
    course = service.import_upload(path, fields.options) if imported is None else imported
    read_s = time.perf_counter() - started
    weather = None if fields.weather is None else path.parent / WEATHER_FILE
    with recording() as kept:
        plan = service.plan_course(course, fields.rider_toml, fields.target, fields.wind, fields.method, path.parent,
                                   warm, fields.preview, weather, fields.start, fields.weather_name)  # fmt: skip
    if plan.solver.get("method") != "collocation":
        kept.kept.clear()  # another engine's plan: a solve inside it (the fastest ride) starts nothing
    if fields.file_format != "view":
        return service.render(plan, fields.file_format, path.parent), None, read_s, kept.last
    view = json.dumps(service.view_dict(plan, course, Path(fields.course_name).stem)).encode("utf-8")
    if not fields.downloads:
        return view, None, read_s, kept.last
    return Staged((view, None, read_s, kept.last), partial(_files, plan))


def _files(plan: Plan) -> dict[str, bytes]:
    """Every file of the plan, written in a temporary folder of its own (the request's is gone by then)."""
    with tempfile.TemporaryDirectory(prefix="optivelo-web-") as folder:
        return {name: service.render(plan, name, Path(folder)) for name in service.FORMATS}


def _response(server: _Server, fields: PlanRequest, answer: Answer, path: Path) -> Response:
    """The HTTP answer to what the worker sent (see :mod:`~optivelo.web.worker`)."""
    kind = answer[0]
    if kind == "ok":
        content, downloads, _ = answer[1]
        if fields.file_format != "view":
            return _file_response(fields.file_format, content)
        if downloads is None:
            return Response(content, media_type="application/json")
        token = uuid.uuid4().hex
        server.plans.put(token, downloads)
        links = {name: f"/api/files/{token}/{spec.filename}" for name, spec in service.FORMATS.items()}
        return JSONResponse({**json.loads(content), "downloads": links})
    if kind == "input":
        return _input_error(_key(answer[1], path), _named(answer[2], path, fields))
    if kind == "infeasible":
        return JSONResponse({"error": answer[1], "limit": answer[2], "kind": "infeasible"}, status_code=422)
    if kind == "failed":
        return JSONResponse({"error": answer[2], "kind": answer[1]}, status_code=422)
    if kind == "timeout":
        message = (f"the plan took longer than {answer[1]:g} s and was stopped; try a coarser grid (resolution), "
                   "a shorter course, or start the server with a larger --max-seconds")  # fmt: skip
        return JSONResponse({"error": message}, status_code=504)
    if kind == "cancelled":
        return JSONResponse({"error": "cancelled: the client went away"}, status_code=499)
    LOG.error("the worker failed on %s:\n%s", fields.course_name, answer[1])
    return JSONResponse({"error": "internal error; the server's log has the details"}, status_code=500)


def _named(text: str, path: Path, fields: PlanRequest) -> str:
    """A reader's message with the temporary path replaced by the name of the uploaded file."""
    return text.replace(str(path), fields.course_name)


def _key(field: str, path: Path) -> str:
    """The key of an error: ``course`` for the uploaded file, which the readers name by its path."""
    return "course" if field == str(path) else field


def _input_error(key: str, message: str) -> JSONResponse:
    return JSONResponse({"error": message, "key": key}, status_code=400)


def _file_response(file_format: str, content: bytes) -> Response:
    """A file of the plan, to be saved under its name."""
    spec = service.FORMATS[file_format]
    headers = {"Content-Disposition": f'attachment; filename="{spec.filename}"'}
    return Response(content, media_type=spec.media_type, headers=headers)
