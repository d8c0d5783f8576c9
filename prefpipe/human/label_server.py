"""The local labelling page: people answer one round of queries in a browser, no MTurk needed.

A Flask app on werkzeug's threaded server, bound to 127.0.0.1 by default. ``GET /`` shows the
next query the named worker has not answered, its two clips side by side (segment a left, b
right), and the four buttons of :data:`~prefpipe.human.answers.ANSWERS` (keys 1-4 or the arrow
keys); the page is ``templates/label_page.html``, rendered with autoescape on. ``POST /answer``
records one answer in the :class:`~prefpipe.human.store.AnswerStore` (on disk, fsynced, before
the reply), whose CSV :func:`prefpipe.human.mturk.import_answers` reads unchanged.

What a request must be to count (anything else records nothing):

- its ``Host`` is the address the server is bound to, with the port (for a loopback address,
  ``localhost`` too): a site that rebinds its own name to 127.0.0.1 is refused (403);
- a POST carries the form token of a page this server rendered (an HMAC under a key made at
  start, valid for :data:`MAX_PAGE_AGE_S`), and its ``Origin``, when the browser sends one, is
  the page's own origin: a form on another site is refused (403);
- every field is valid: a worker name, a query of this round, one of the four answers,
  ``shown_at`` a finite time, not in the future, at most :data:`MAX_PAGE_AGE_S` ago, and no other
  field (400 with the reason, on the page).

Clips are served only by their names (:func:`~prefpipe.human.hits.clip_filename`) from the clips
folder, with Range support (werkzeug's file response); any other path is 404. The page does not
authenticate people: whoever can open it can answer under any name.

Run it with :func:`serve`; tests use :func:`make_server` on port 0 in a thread.
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import math
import re
import secrets
import socket
import time
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import flask
import jinja2
import pandas as pd
from flask.typing import ResponseReturnValue
from werkzeug.datastructures import MultiDict
from werkzeug.serving import ThreadedWSGIServer, WSGIRequestHandler

from prefpipe.human.answers import ANSWERS, CHOICES, Choice
from prefpipe.human.hits import Side, clip_filename, round_queries
from prefpipe.human.store import AnswerStore, page_clip_url

MAX_WORKER_LEN = 100
MAX_PAGE_AGE_S = 24 * 3600
"""How long a rendered page can be answered (its token and ``shown_at``): one day."""
CLOCK_SLACK_S = 2.0
"""How far in the future ``shown_at`` may lie (it is the server's own clock, rounded)."""
FORM_FIELDS = ("worker", "query_id", "shown_at", "csrf_token", "choice")
_CLIP_NAME = re.compile(r"[A-Za-z0-9_.-]+\.mp4")
_MAX_BODY = 64 * 1024
_WILDCARDS = ("", "0.0.0.0", "::")


class LabelServerError(Exception):
    """The page cannot be served as asked (the message says why and what to do)."""


class PortInUseError(LabelServerError):
    """Another program listens on the port."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__(f"port {port} on {host} is in use; choose another with --port")
        self.host, self.port = host, port


class FormTokens:
    """Per-page-load form tokens, ``<issued>.<nonce>.<hmac>``, signed with a key made at start.

    A token proves that the form was rendered by this server (a page on another site cannot
    read one). It stays valid for ``max_age_s``, so a second click or the back button still
    works; answering a query twice is harmless (the store keeps the first answer).
    """

    def __init__(self, max_age_s: float = MAX_PAGE_AGE_S) -> None:
        self._key = secrets.token_bytes(32)
        self.max_age_s = max_age_s

    def _mac(self, msg: str) -> bytes:
        return hmac.new(self._key, msg.encode(), hashlib.sha256).hexdigest().encode()

    def issue(self, now: float) -> str:
        msg = f"{int(now)}.{secrets.token_urlsafe(12)}"
        return f"{msg}.{self._mac(msg).decode()}"

    def problem(self, token: str, now: float) -> str:
        """Why ``token`` is refused, or an empty string when it is valid."""
        if not token:
            return "the form holds no csrf_token; reload the page"
        msg, _, mac = token.rpartition(".")
        if not msg or not hmac.compare_digest(mac.encode(), self._mac(msg)):
            return "the form's csrf_token was not issued by this server; reload the page"
        if now - int(msg.split(".")[0]) > self.max_age_s:
            return "the form's csrf_token has expired; reload the page"
        return ""


@dataclass(frozen=True)
class Posted:
    """A validated answer form."""

    worker: str
    query_id: int
    choice: Choice
    work_time_s: int


def clean_worker(value: str) -> str:
    """The worker name, stripped; raises ValueError for a bad one."""
    w = value.strip()
    if not w:
        raise ValueError("enter your name first")
    if len(w) > MAX_WORKER_LEN:
        raise ValueError(f"the name is longer than {MAX_WORKER_LEN} characters")
    if any(unicodedata.category(c).startswith("C") for c in w):
        raise ValueError("the name holds control characters")
    return w


def parse_answer_form(form: MultiDict[str, str], store: AnswerStore, now: float) -> Posted:
    """Checks every field of a posted answer.

    Raises:
        ValueError: a missing, repeated, unknown or invalid field (the message names it).
    """
    for name in form:
        if name not in FORM_FIELDS:
            raise ValueError(f"unexpected form field {name[:40]!r}")
        if len(form.getlist(name)) > 1:
            raise ValueError(f"form field {name!r} is given {len(form.getlist(name))} times")
    worker = clean_worker(form.get("worker", ""))
    choice = form.get("choice", "")
    if choice not in CHOICES:
        raise ValueError(f"unknown answer {choice[:40]!r}; expected one of {', '.join(CHOICES)}")
    try:
        qid = int(form.get("query_id", ""))
    except ValueError:
        raise ValueError("the form holds no query id") from None
    if qid not in store.query_ids:
        raise ValueError(f"query {qid} is not in round {store.round}")
    raw = form.get("shown_at", "")
    try:
        shown_at = float(raw)
    except ValueError:
        raise ValueError(f"shown_at {raw[:40]!r} is not a time in seconds; reload it") from None
    if not math.isfinite(shown_at):
        raise ValueError(f"shown_at {raw[:40]!r} is not a finite time; reload the page")
    if shown_at > now + CLOCK_SLACK_S:
        raise ValueError(f"shown_at {raw[:40]!r} lies in the future; reload the page")
    if now - shown_at > MAX_PAGE_AGE_S:
        raise ValueError(
            f"shown_at {raw[:40]!r} is more than {MAX_PAGE_AGE_S // 3600} hours ago; "
            "reload the page"
        )
    return Posted(worker, qid, choice, max(0, round(now - shown_at)))


def allowed_hosts(host: str, port: int) -> frozenset[str]:
    """The ``Host`` header values that name the server bound to ``host:port``."""
    names = {host}
    if host in ("127.0.0.1", "localhost"):
        names = {"127.0.0.1", "localhost"}
    elif host == "::1":
        names = {"::1", "localhost"}
    shown = {f"[{n}]" if ":" in n else n for n in names}
    return frozenset({f"{n}:{port}" for n in shown} | (shown if port == 80 else set()))


def _refuse(status: int, why: str) -> flask.Response:
    return flask.Response(f"Refused: {why}. Nothing was recorded.\n", status, mimetype="text/plain")


def create_app(
    store: AnswerStore, clips_dir: Path, hosts: frozenset[str], tokens: FormTokens
) -> flask.Flask:
    """The page's Flask app: ``GET /``, ``POST /answer``, ``GET /clips/<name>``."""
    app = flask.Flask(__name__, static_folder=None)
    app.jinja_options = {"autoescape": True, "undefined": jinja2.StrictUndefined}
    app.config["MAX_CONTENT_LENGTH"] = _MAX_BODY

    def page(worker: str, error: str = "", status: int = 200) -> flask.Response:
        qid = store.next_query(worker) if worker else store.query_ids[0]
        clips = []
        if qid is not None:
            sides: tuple[tuple[str, Side], ...] = (("Left", "a"), ("Right", "b"))
            for side, s in sides:
                name = clip_filename(store.task, qid, s)
                clips.append(
                    {
                        "side": side,
                        "url": page_clip_url(store.task, qid, s),
                        "name": name,
                        "exists": (clips_dir / name).is_file(),
                    }
                )
        now = time.time()
        nonce = secrets.token_urlsafe(16)
        html = flask.render_template(
            "label_page.html",
            task=store.task,
            round=store.round,
            worker=worker,
            answered=store.n_answered(worker) if worker else 0,
            total=len(store.query_ids),
            error=error,
            max_len=MAX_WORKER_LEN,
            done=qid is None,
            query_id=qid if qid is not None else "",
            shown_at=f"{now:.3f}",
            csrf_token=tokens.issue(now),
            clips=clips,
            answers=ANSWERS,
            key_map={k: a.element_id for a in ANSWERS for k in a.keys},
            script_nonce=nonce,
        )
        resp = flask.Response(html, status, mimetype="text/html")
        resp.headers["Content-Security-Policy"] = (
            f"default-src 'self'; script-src 'nonce-{nonce}'; style-src 'unsafe-inline'; "
            "frame-ancestors 'none'; form-action 'self'; base-uri 'none'"
        )
        resp.headers["Cache-Control"] = "no-store"
        return resp

    @app.before_request
    def check_host() -> flask.Response | None:
        if flask.request.host.lower() not in hosts:
            return _refuse(403, f"Host {flask.request.host[:80]!r} is not this page's address")
        return None

    @app.after_request
    def headers(resp: flask.Response) -> flask.Response:
        resp.headers["X-Content-Type-Options"] = "nosniff"
        resp.headers["X-Frame-Options"] = "DENY"
        resp.headers["Referrer-Policy"] = "same-origin"  # no-referrer would make Origin "null"
        return resp

    @app.get("/")
    def index() -> flask.Response:
        raw = flask.request.args.get("worker", "")
        try:
            worker = clean_worker(raw) if raw.strip() else ""
        except ValueError as err:
            return page("", str(err), 400)
        return page(worker)

    @app.post("/answer")
    def answer() -> ResponseReturnValue:
        origin = flask.request.headers.get("Origin")
        if origin is not None and origin.lower() != f"http://{flask.request.host.lower()}":
            return _refuse(403, f"the form was posted from another site ({origin[:80]!r})")
        now = time.time()
        form = flask.request.form
        why = tokens.problem(form.get("csrf_token", ""), now)
        if why:
            return _refuse(403, why)
        try:
            posted = parse_answer_form(form, store, now)
        except ValueError as err:
            try:
                shown = clean_worker(form.get("worker", ""))
            except ValueError:
                shown = ""
            return page(shown, str(err), 400)
        store.record(posted.worker, posted.query_id, posted.choice, posted.work_time_s)
        return flask.redirect("/?worker=" + quote(posted.worker), 303)

    @app.get("/clips/<path:name>")
    def clip(name: str) -> flask.Response:
        if not _CLIP_NAME.fullmatch(name):
            flask.abort(404)
        return flask.send_from_directory(clips_dir, name, mimetype="video/mp4", max_age=0)

    return app


class _QuietHandler(WSGIRequestHandler):
    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        pass


class LabelServer(ThreadedWSGIServer):
    """The labelling page's server, bound, not yet serving; ``store`` holds the answers."""

    def __init__(
        self, host: str, sock: socket.socket, store: AnswerStore, clips_dir: Path, quiet: bool
    ) -> None:
        port = int(sock.getsockname()[1])
        self.store = store
        app = create_app(store, clips_dir, allowed_hosts(host, port), FormTokens())
        handler = _QuietHandler if quiet else WSGIRequestHandler
        super().__init__(host, port, app, handler=handler, fd=sock.fileno())
        sock.close()  # the server holds its own duplicate of the listening socket

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"


def _listen(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        return socket.create_server((host, port), family=family)
    except OSError as err:
        if err.errno == errno.EADDRINUSE:
            raise PortInUseError(host, port) from None
        raise LabelServerError(f"cannot listen on {host} port {port}: {err.strerror}") from None


def make_server(
    task: str,
    round: int,
    queries: pd.DataFrame,
    clips_dir: Path,
    out_csv: Path,
    host: str = "127.0.0.1",
    port: int = 8000,
    quiet: bool = False,
) -> LabelServer:
    """Builds the server (bound, not yet serving) for one round of one task's queries.

    Args:
        task: the task name, written to every answer (the importer checks it).
        round: which round of the query table to label.
        queries: the query table (query_id, round, ...).
        clips_dir: folder with the clips (:func:`prefpipe.human.hits.clip_filename` names).
        out_csv: answers CSV; appended to, and read back on start.
        host: address to bind, and the one people open; keep 127.0.0.1 unless the page must be
            reached from elsewhere (then give the machine's address, not a wildcard).
        port: TCP port; 0 picks a free one (``server.url`` tells which).
        quiet: do not log requests.

    Raises:
        DataError: the round holds no query, or out_csv has other columns.
        PortInUseError: another program listens on the port.
        LabelServerError: a wildcard host, or the address cannot be bound.
    """
    if host in _WILDCARDS:
        raise LabelServerError(
            f"--host {host!r} is a wildcard; give the address people will open (requests are "
            "checked against it), e.g. 127.0.0.1 or this machine's LAN address"
        )
    ids = tuple(int(q) for q in round_queries(queries, round)["query_id"].to_numpy())
    store = AnswerStore(task, int(round), ids, Path(out_csv))
    store.load()
    return LabelServer(host, _listen(host, port), store, Path(clips_dir), quiet)


def serve(
    task: str,
    round: int,
    queries: pd.DataFrame,
    clips_dir: Path,
    out_csv: Path,
    host: str = "127.0.0.1",
    port: int = 8000,
) -> None:
    """Serves the labelling page until Ctrl-C; every answer is on disk when it is submitted.

    Raises:
        DataError, PortInUseError, LabelServerError: as :func:`make_server`.
    """
    server = make_server(task, round, queries, clips_dir, out_csv, host, port)
    print(
        f"Labelling {task} round {round}: open {server.url}  (Ctrl-C to stop); "
        f"answers -> {out_csv}",
        flush=True,
    )
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
