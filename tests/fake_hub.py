"""A minimal in-process Hugging Face Hub stand-in for tests (loopback only, no LFS, no xet).

It implements only the endpoints that huggingface_hub 1.33's real client code calls for the
LeRobot push/pull round trip, read off the installed source:

- ``HfApi.create_repo``: ``POST /api/repos/create`` (409 when the repo exists; ``exist_ok=True``
  accepts that).
- ``HfApi.upload_folder``: ``POST /api/{type}s/{repo}/preupload/{rev}`` (``_commit_api._fetch_upload_modes``;
  every file is answered ``uploadMode: "regular"``, so the contents travel base64-encoded inside the
  commit and neither LFS nor xet is ever used, even with ``hf_xet`` installed: the streamed pipeline of
  ``_upload_pipeline.py`` only opens a xet upload for non-regular files) and
  ``POST /api/{type}s/{repo}/commit/{rev}`` (NDJSON: a ``header`` line, then ``file`` /
  ``deletedFile`` / ``deletedFolder`` lines; ``lfsFile`` is refused with 400).
- ``HfApi.repo_info`` / ``model_info``: ``GET /api/{type}s/{repo}`` and ``.../revision/{rev}``.
- ``HfApi.list_repo_tree`` (used by ``snapshot_download``): ``GET /api/{type}s/{repo}/tree/{rev}``.
- ``hf_hub_download``: ``HEAD`` and ``GET /{repo}/resolve/{rev}/{path}`` with ``X-Repo-Commit``, ``ETag``
  (the git blob sha1 of the file) and ``Content-Length``; no ``X-Xet-*`` header is ever sent, so
  downloads take the plain HTTP path too. Errors carry ``X-Error-Code`` (RepoNotFound,
  RevisionNotFound, EntryNotFound) so the client raises its usual typed errors.

One request does not follow ``HF_ENDPOINT``: ``ModelCard.validate()`` (called by LeRobot's
``PreTrainedPolicy.generate_model_card`` on every push) posts to the hard-coded
``https://huggingface.co/api/validate-yaml``. ``FakeHub.client_env`` therefore also puts a generated
``sitecustomize.py`` on the subprocess's ``PYTHONPATH`` that installs, through huggingface_hub's public
``set_client_factory``, an httpx client whose requests to ``*huggingface.co`` are re-addressed to this
hub (which answers ``POST /api/validate-yaml``, also called through ``HF_ENDPOINT`` by
``upload_folder`` when a README.md is uploaded, with no errors). Nothing leaves the machine, and any other
request to huggingface.co shows up in ``FakeHub.unhandled``.

Every request is recorded in ``FakeHub.requests`` (those re-addressed from huggingface.co also in
``FakeHub.redirected``) and anything not handled in
``FakeHub.unhandled`` (answered 404), so a test can assert the client stayed on this surface.

Clients find it through the environment (huggingface_hub reads these at import, so set them in a
subprocess): ``HF_ENDPOINT=hub.endpoint``, ``HF_TOKEN=dummy``, a temporary ``HF_HOME`` /
``HF_HUB_CACHE``, and ``HF_HUB_OFFLINE`` unset or ``0``. See ``FakeHub.client_env``.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import threading
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

REPO_TYPES = {"models": "model", "datasets": "dataset", "spaces": "space"}

# Written as sitecustomize.py into a temporary folder on the client's PYTHONPATH (see module doc).
_SITECUSTOMIZE = """\
import os

_target = os.environ.get("FAKE_HUB_REDIRECT_HF_CO")
if _target:
    from urllib.parse import urlsplit

    import httpx

    _url = urlsplit(_target)

    class _ToFakeHub(httpx.HTTPTransport):
        def handle_request(self, request):
            request.headers["X-Fake-Hub-Redirected-From"] = request.url.host
            request.url = request.url.copy_with(scheme=_url.scheme, host=_url.hostname, port=_url.port)
            request.headers["Host"] = _url.netloc
            return super().handle_request(request)

    def _client():
        from huggingface_hub.utils._http import hf_request_event_hook

        return httpx.Client(
            event_hooks={"request": [hf_request_event_hook]},
            follow_redirects=True,
            timeout=None,
            mounts={"all://huggingface.co": _ToFakeHub(), "all://*.huggingface.co": _ToFakeHub()},
        )

    import huggingface_hub

    huggingface_hub.set_client_factory(_client)
"""


def git_blob_sha1(data: bytes) -> str:
    """The oid git (and the Hub, for regular files) gives a blob."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


@dataclass
class Commit:
    oid: str
    message: str
    files: dict[str, bytes]  # the full tree at this commit


@dataclass
class Repo:
    repo_id: str
    repo_type: str
    private: bool = False
    commits: list[Commit] = field(default_factory=list)
    branches: dict[str, str] = field(default_factory=dict)  # branch -> commit oid

    def resolve(self, revision: str) -> Commit | None:
        oid = self.branches.get(revision, revision)
        for commit in self.commits:
            if commit.oid == oid:
                return commit
        return None


class FakeHub:
    """``with FakeHub() as hub:`` serves on ``hub.endpoint`` (127.0.0.1, a free port) in a thread."""

    def __init__(self) -> None:
        self.repos: dict[tuple[str, str], Repo] = {}
        self.requests: list[tuple[str, str]] = []
        self.unhandled: list[tuple[str, str]] = []
        # Requests the client addressed to huggingface.co itself (re-addressed here by sitecustomize).
        self.redirected: list[tuple[str, str, str]] = []  # (method, path, original host)
        self.lock = threading.Lock()
        self._server: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    # ---- lifecycle -----------------------------------------------------------------------------
    def start(self) -> FakeHub:
        hub = self

        class Handler(_Handler):
            fake_hub = hub

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="fake-hub", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> FakeHub:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def port(self) -> int:
        assert self._server is not None, "FakeHub is not running"
        return self._server.server_address[1]

    @property
    def endpoint(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def client_env(self, base_env: dict[str, str], hf_home: Path | str) -> dict[str, str]:
        """A copy of ``base_env`` that points huggingface_hub at this hub, online, with a fresh cache."""
        hf_home = Path(hf_home)
        site_dir = hf_home / "fake_hub_site"
        site_dir.mkdir(parents=True, exist_ok=True)
        (site_dir / "sitecustomize.py").write_text(_SITECUSTOMIZE)
        env = dict(base_env)
        for key in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE", "HF_HUB_DISABLE_XET"):
            env.pop(key, None)
        env.update(
            HF_ENDPOINT=self.endpoint,
            HF_TOKEN="dummy",
            HF_HOME=str(hf_home),
            HF_HUB_CACHE=str(hf_home / "hub"),
            HF_HUB_DISABLE_TELEMETRY="1",
            HF_HUB_DISABLE_PROGRESS_BARS="1",
            FAKE_HUB_REDIRECT_HF_CO=self.endpoint,
            PYTHONPATH=os.pathsep.join(p for p in (str(site_dir), base_env.get("PYTHONPATH", "")) if p),
            NO_PROXY="127.0.0.1,localhost",
            no_proxy="127.0.0.1,localhost",
        )
        for key in ("HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY", "http_proxy", "https_proxy", "all_proxy"):
            env.pop(key, None)
        return env

    # ---- inspection ----------------------------------------------------------------------------
    def repo(self, repo_id: str, repo_type: str = "model") -> Repo:
        return self.repos[(repo_type, repo_id)]

    def files(self, repo_id: str, revision: str = "main", repo_type: str = "model") -> dict[str, bytes]:
        commit = self.repo(repo_id, repo_type).resolve(revision)
        assert commit is not None, f"no revision {revision!r} in {repo_id}"
        return dict(commit.files)

    # ---- state changes (called by the handler under the lock) -----------------------------------
    def _create_repo(self, repo_id: str, repo_type: str, private: bool) -> bool:
        key = (repo_type, repo_id)
        if key in self.repos:
            return False
        repo = Repo(repo_id=repo_id, repo_type=repo_type, private=private)
        # The real Hub seeds a new repo with a .gitattributes commit.
        self._commit(repo, "main", "initial commit", {".gitattributes": b"*.safetensors filter=lfs\n"}, [])
        self.repos[key] = repo
        return True

    def _commit(
        self, repo: Repo, branch: str, message: str, added: dict[str, bytes], deleted: list[tuple[str, bool]]
    ) -> Commit:
        parent = repo.resolve(branch)
        files = dict(parent.files) if parent is not None else {}
        for path, is_folder in deleted:
            if is_folder:
                prefix = path.rstrip("/") + "/"
                files = {p: b for p, b in files.items() if not p.startswith(prefix)}
            else:
                files.pop(path, None)
        files.update(added)
        digest = hashlib.sha1()
        digest.update((parent.oid if parent else "").encode())
        digest.update(message.encode())
        for path in sorted(files):
            digest.update(path.encode() + b"\0" + git_blob_sha1(files[path]).encode())
        digest.update(str(len(repo.commits)).encode())
        commit = Commit(oid=digest.hexdigest(), message=message, files=files)
        repo.commits.append(commit)
        repo.branches[branch] = commit.oid
        return commit


class _Handler(BaseHTTPRequestHandler):
    fake_hub: FakeHub
    protocol_version = "HTTP/1.1"

    def log_message(self, format, *args) -> None:  # noqa: A002 (silence the default stderr log)
        pass

    # ---- responses -------------------------------------------------------------------------------
    def _send(self, status: int, body: bytes = b"", headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.command != "HEAD" and body:
            self.wfile.write(body)

    def _json(self, status: int, obj, headers: dict[str, str] | None = None) -> None:
        self._send(status, json.dumps(obj).encode(), {"Content-Type": "application/json", **(headers or {})})

    def _error(self, status: int, code: str | None, message: str, headers: dict[str, str] | None = None) -> None:
        extra = dict(headers or {})
        if code is not None:
            extra["X-Error-Code"] = code
        extra["X-Error-Message"] = message
        self._json(status, {"error": message}, extra)

    def _body(self) -> bytes:
        length = int(self.headers.get("Content-Length") or 0)
        return self.rfile.read(length) if length else b""

    # ---- routing ---------------------------------------------------------------------------------
    def do_HEAD(self) -> None:  # noqa: N802
        self._route()

    def do_GET(self) -> None:  # noqa: N802
        self._route()

    def do_POST(self) -> None:  # noqa: N802
        self._route()

    def _route(self) -> None:
        hub = self.fake_hub
        url = urlsplit(self.path)
        parts = [unquote(p) for p in url.path.split("/") if p]
        query = parse_qs(url.query)
        with hub.lock:
            hub.requests.append((self.command, url.path))
            original_host = self.headers.get("X-Fake-Hub-Redirected-From")
            if original_host:
                hub.redirected.append((self.command, url.path, original_host))
        body = self._body() if self.command == "POST" else b""
        try:
            handled = self._dispatch(parts, query, body)
        except Exception as exc:  # a bug here must show up as a server error, not a hang
            self._error(500, None, f"fake hub error: {exc!r}")
            return
        if not handled:
            with hub.lock:
                hub.unhandled.append((self.command, url.path))
            self._error(404, None, f"fake hub: no route for {self.command} {url.path}")

    def _dispatch(self, parts: list[str], query: dict, body: bytes) -> bool:
        cmd = self.command
        if cmd == "POST" and parts == ["api", "validate-yaml"]:  # README metadata check: accept every card
            self._json(200, {"errors": [], "warnings": []})
            return True
        if cmd == "POST" and parts == ["api", "repos", "create"]:
            self._create_repo(json.loads(body or b"{}"))
            return True
        if len(parts) >= 4 and parts[0] == "api" and parts[1] in REPO_TYPES:
            repo_type = REPO_TYPES[parts[1]]
            repo_id = f"{parts[2]}/{parts[3]}"
            rest = parts[4:]
            if cmd == "POST" and len(rest) >= 2 and rest[0] == "preupload":
                self._preupload(repo_type, repo_id, "/".join(rest[1:]), json.loads(body or b"{}"))
                return True
            if cmd == "POST" and len(rest) >= 2 and rest[0] == "commit":
                self._commit(repo_type, repo_id, "/".join(rest[1:]), body)
                return True
            if cmd == "GET" and rest == []:
                self._info(repo_type, repo_id, "main")
                return True
            if cmd == "GET" and len(rest) == 2 and rest[0] == "revision":
                self._info(repo_type, repo_id, rest[1])
                return True
            if cmd == "GET" and len(rest) >= 2 and rest[0] == "tree":
                self._tree(repo_type, repo_id, rest[1], "/".join(rest[2:]), query)
                return True
            return False
        # /{ns}/{name}/resolve/{rev}/{path...}  (models; datasets/spaces are prefixed)
        repo_type = "model"
        if parts and parts[0] in REPO_TYPES and len(parts) >= 5 and parts[3] == "resolve":
            repo_type = REPO_TYPES[parts[0]]
            parts = parts[1:]
        if cmd in ("GET", "HEAD") and len(parts) >= 5 and parts[2] == "resolve":
            self._resolve(repo_type, f"{parts[0]}/{parts[1]}", parts[3], "/".join(parts[4:]))
            return True
        return False

    # ---- endpoints -------------------------------------------------------------------------------
    def _lookup(self, repo_type: str, repo_id: str) -> Repo | None:
        repo = self.fake_hub.repos.get((repo_type, repo_id))
        if repo is None:
            self._error(404, "RepoNotFound", f"Repository not found: {repo_type} {repo_id}")
        return repo

    def _create_repo(self, payload: dict) -> None:
        name, org = payload.get("name"), payload.get("organization")
        repo_type = payload.get("type") or "model"
        if not name:
            self._error(400, None, "missing repo name")
            return
        repo_id = f"{org}/{name}" if org else f"tester/{name}"
        with self.fake_hub.lock:
            created = self.fake_hub._create_repo(repo_id, repo_type, payload.get("visibility") == "private")
        prefix = "" if repo_type == "model" else f"{repo_type}s/"
        url = f"{self.fake_hub.endpoint}/{prefix}{repo_id}"
        if not created:
            self._json(409, {"error": "You already created this model repo", "url": url})
            return
        self._json(200, {"url": url, "name": repo_id, "id": repo_id})

    def _preupload(self, repo_type: str, repo_id: str, revision: str, payload: dict) -> None:
        with self.fake_hub.lock:
            repo = self._lookup(repo_type, repo_id)
            if repo is None:
                return
            commit = repo.resolve(revision)
            existing = commit.files if commit is not None else {}
            files = [
                {
                    "path": f["path"],
                    "uploadMode": "regular",  # contents inline in the commit: no LFS, no xet
                    "shouldIgnore": False,
                    "oid": git_blob_sha1(existing[f["path"]]) if f["path"] in existing else None,
                }
                for f in payload.get("files", [])
            ]
        self._json(200, {"files": files, "commitOid": commit.oid if commit else None})

    def _commit(self, repo_type: str, repo_id: str, revision: str, body: bytes) -> None:
        lines = [json.loads(line) for line in body.splitlines() if line.strip()]
        header = next((item["value"] for item in lines if item.get("key") == "header"), None)
        if header is None:
            self._error(400, None, "commit payload has no header line")
            return
        added: dict[str, bytes] = {}
        deleted: list[tuple[str, bool]] = []
        for item in lines:
            key, value = item.get("key"), item.get("value", {})
            if key == "file":
                if value.get("encoding") != "base64":
                    self._error(400, None, f"unsupported encoding {value.get('encoding')!r}")
                    return
                added[value["path"]] = base64.b64decode(value["content"])
            elif key in ("deletedFile", "deletedFolder"):
                deleted.append((value["path"], key == "deletedFolder"))
            elif key == "lfsFile":
                self._error(400, None, f"fake hub takes no LFS files ({value.get('path')})")
                return
            elif key != "header":
                self._error(400, None, f"unknown commit operation {key!r}")
                return
        with self.fake_hub.lock:
            repo = self._lookup(repo_type, repo_id)
            if repo is None:
                return
            parent = repo.resolve(revision)
            if parent is None and revision != "main":
                self._error(404, "RevisionNotFound", f"Invalid rev id: {revision}")
                return
            expected = header.get("parentCommit")
            if expected is not None and parent is not None and expected != parent.oid:
                self._error(412, None, "parentCommit is not the head of the branch")
                return
            message = header.get("summary", "")
            commit = self.fake_hub._commit(repo, revision, message, added, deleted)
        prefix = "" if repo_type == "model" else f"{repo_type}s/"
        self._json(
            200,
            {
                "success": True,
                "commitOid": commit.oid,
                "commitUrl": f"{self.fake_hub.endpoint}/{prefix}{repo_id}/commit/{commit.oid}",
                "hookOutput": "",
            },
        )

    def _info(self, repo_type: str, repo_id: str, revision: str) -> None:
        with self.fake_hub.lock:
            repo = self._lookup(repo_type, repo_id)
            if repo is None:
                return
            commit = repo.resolve(revision)
            if commit is None:
                self._error(404, "RevisionNotFound", f"Invalid rev id: {revision}")
                return
            info = {
                "id": repo_id,
                "_id": hashlib.sha1(repo_id.encode()).hexdigest()[:24],
                "author": repo_id.split("/")[0],
                "sha": commit.oid,
                "private": repo.private,
                "disabled": False,
                "gated": False,
                "tags": [],
                "siblings": [{"rfilename": path} for path in sorted(commit.files)],
            }
        self._json(200, info)

    def _tree(self, repo_type: str, repo_id: str, revision: str, path_in_repo: str, query: dict) -> None:
        with self.fake_hub.lock:
            repo = self._lookup(repo_type, repo_id)
            if repo is None:
                return
            commit = repo.resolve(revision)
            if commit is None:
                self._error(404, "RevisionNotFound", f"Invalid rev id: {revision}")
                return
            files = dict(commit.files)
        recursive = query.get("recursive", ["False"])[0].lower() == "true"
        prefix = path_in_repo.strip("/") + "/" if path_in_repo else ""
        entries, folders = [], set()
        for path in sorted(files):
            if not path.startswith(prefix):
                continue
            rel = path[len(prefix) :]
            if "/" in rel and not recursive:
                folders.add(prefix + rel.split("/", 1)[0])
                continue
            if recursive:  # list the intermediate folders too, as the Hub does
                segments = rel.split("/")[:-1]
                for i in range(1, len(segments) + 1):
                    folders.add(prefix + "/".join(segments[:i]))
            data = files[path]
            entries.append({"type": "file", "path": path, "size": len(data), "oid": git_blob_sha1(data)})
        entries += [{"type": "directory", "path": f, "oid": "0" * 40, "size": 0} for f in sorted(folders)]
        self._json(200, entries)

    def _resolve(self, repo_type: str, repo_id: str, revision: str, path: str) -> None:
        with self.fake_hub.lock:
            repo = self._lookup(repo_type, repo_id)
            if repo is None:
                return
            commit = repo.resolve(revision)
            if commit is None:
                self._error(404, "RevisionNotFound", f"Invalid rev id: {revision}")
                return
            data = commit.files.get(path)
        if data is None:
            self._error(404, "EntryNotFound", f"Entry not found: {path}", {"X-Repo-Commit": commit.oid})
            return
        self._send(
            200,
            data,
            {
                "Content-Type": "application/octet-stream",
                "X-Repo-Commit": commit.oid,
                "ETag": f'"{git_blob_sha1(data)}"',
                "Accept-Ranges": "none",
            },
        )
