"""A tiny in-memory Hugging Face Hub for tests, spoken over real HTTP.

It implements the subset of the Hub HTTP protocol that ``huggingface_hub`` 1.33 uses for LeRobot's dataset and
policy pushes and for ``snapshot_download`` / ``hf_hub_download``:

* ``GET  /api/whoami-v2``
* ``POST /api/repos/create`` (409 *with* ``{"url"}`` when the repo exists: ``create_repo(exist_ok=True)`` reads it),
  ``DELETE /api/repos/delete``
* ``POST /api/validate-yaml`` (parses the README front matter; 400 with ``errors`` when it is not a YAML mapping)
* ``POST /api/{t}s/{id}/preupload/{rev}``: always answers ``"regular"``, so every file's bytes travel base64-encoded
  inside the commit (no LFS, no Xet); fine for test-sized data
* ``POST /api/{t}s/{id}/commit/{rev}``: ndjson lines ``header`` / ``file`` / ``deletedFile`` / ``deletedFolder``
* ``POST|DELETE /api/{t}s/{id}/branch/{branch}``, ``POST /api/{t}s/{id}/tag/{rev}``, ``DELETE .../tag/{tag}``
* ``GET  /api/{t}s/{id}/refs``, ``GET /api/{t}s/{id}[/revision/{rev}]`` (repo info with siblings),
  ``GET /api/{t}s/{id}/tree/{rev}[/{path}]`` (``recursive``), ``POST /api/{t}s/{id}/paths-info/{rev}``,
  ``GET /api/{t}s/{id}/commits/{rev}``
* ``HEAD|GET /[datasets/|spaces/]{id}/resolve/{rev}/{path}`` with ``X-Repo-Commit``, ``ETag``, ``Content-Length``
  and ``Range`` support
* typed 404s: ``X-Error-Code: RepoNotFound | RevisionNotFound | EntryNotFound``

Commit SHAs are ``sha1(uuid4())``: unique across runs, because ``hf_hub_download`` trusts a cached
``snapshots/<commit>/`` folder and deterministic SHAs would serve stale files from an earlier test session.

Every request is recorded in :attr:`FakeHub.calls` as ``(method, path)``.

Usage::

    with FakeHub() as hub:
        os.environ["HF_ENDPOINT"] = hub.endpoint  # before huggingface_hub is imported
        ...
        hub.repo("dataset", "user/name").files("main")
"""

from __future__ import annotations

import base64
import hashlib
import json
import threading
import time
import uuid
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, unquote, urlsplit

USER = "tester"
REPO_TYPES = ("model", "dataset", "space")
_PREFIX = {"model": "", "dataset": "datasets/", "space": "spaces/"}
_GITATTRIBUTES = b"*.safetensors filter=lfs diff=lfs merge=lfs -text\n*.parquet filter=lfs diff=lfs merge=lfs -text\n"


def _new_sha() -> str:
    return hashlib.sha1(uuid.uuid4().bytes).hexdigest()


def git_blob_sha(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S.000Z", time.gmtime())


@dataclass
class Commit:
    sha: str
    files: dict[str, bytes]
    parent: str | None
    title: str
    message: str
    date: str = field(default_factory=_now_iso)


@dataclass
class Repo:
    repo_type: str
    repo_id: str
    private: bool = False
    commits: dict[str, Commit] = field(default_factory=dict)
    branches: dict[str, str] = field(default_factory=dict)
    tags: dict[str, str] = field(default_factory=dict)
    created_at: str = field(default_factory=_now_iso)

    def __post_init__(self) -> None:
        if not self.commits:
            first = Commit(_new_sha(), {".gitattributes": _GITATTRIBUTES}, None, "initial commit", "")
            self.commits[first.sha] = first
            self.branches["main"] = first.sha

    def resolve(self, revision: str) -> Commit | None:
        revision = unquote(revision)
        if revision in self.branches:
            return self.commits[self.branches[revision]]
        if revision in self.tags:
            return self.commits[self.tags[revision]]
        if revision.startswith("refs/heads/") and revision[11:] in self.branches:
            return self.commits[self.branches[revision[11:]]]
        if revision.startswith("refs/tags/") and revision[10:] in self.tags:
            return self.commits[self.tags[revision[10:]]]
        if revision in self.commits:
            return self.commits[revision]
        if len(revision) >= 7:
            hits = [c for sha, c in self.commits.items() if sha.startswith(revision)]
            if len(hits) == 1:
                return hits[0]
        return None

    def files(self, revision: str = "main") -> dict[str, bytes]:
        """The files at ``revision`` (branch, tag or sha); KeyError if it does not exist."""
        commit = self.resolve(revision)
        if commit is None:
            raise KeyError(revision)
        return dict(commit.files)

    def history(self, revision: str = "main") -> list[Commit]:
        out, commit = [], self.resolve(revision)
        while commit is not None:
            out.append(commit)
            commit = self.commits.get(commit.parent) if commit.parent else None
        return out


class HubError(Exception):
    def __init__(self, status: int, message: str, code: str | None = None, body: dict | None = None):
        super().__init__(message)
        self.status, self.message, self.code, self.body = status, message, code, body


class FakeHub:
    """Start with ``with FakeHub() as hub`` (or :meth:`start` / :meth:`stop`); state lives in :attr:`repos`."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0):
        self.repos: dict[tuple[str, str], Repo] = {}
        self.calls: list[tuple[str, str]] = []
        self.lock = threading.RLock()
        hub = self

        class Handler(_Handler):
            fake = hub

        # Bind now (the port, hence :attr:`endpoint`, is known and reserved) but listen only in :meth:`start`: until
        # then a connection is refused at once instead of hanging in the listen backlog.
        self._server = ThreadingHTTPServer((host, port), Handler, bind_and_activate=False)
        self._server.daemon_threads = True
        try:
            self._server.server_bind()
        except BaseException:
            self._server.server_close()
            raise
        self._thread: threading.Thread | None = None

    @property
    def endpoint(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}"

    def start(self) -> FakeHub:
        if self._thread is None:
            self._server.server_activate()
            self._thread = threading.Thread(target=self._server.serve_forever, name="fake-hub", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is not None:
            self._server.shutdown()
            self._thread.join(timeout=5)
            self._thread = None
        self._server.server_close()

    def __enter__(self) -> FakeHub:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ----------------------------------------------------------------------------------------------- helpers
    def repo(self, repo_type: str, repo_id: str) -> Repo:
        return self.repos[(repo_type, repo_id)]

    def has_repo(self, repo_type: str, repo_id: str) -> bool:
        return (repo_type, repo_id) in self.repos

    def reset(self) -> None:
        with self.lock:
            self.repos.clear()
            self.calls.clear()

    def url_for(self, repo_type: str, repo_id: str) -> str:
        return f"{self.endpoint}/{_PREFIX[repo_type]}{repo_id}"


class _Handler(BaseHTTPRequestHandler):
    fake: FakeHub
    protocol_version = "HTTP/1.1"  # keep-alive, as httpx expects; every response carries Content-Length

    def log_message(self, format: str, *args) -> None:  # silence the default stderr access log
        pass

    # -------------------------------------------------------------------------------------------- plumbing
    def _body(self) -> bytes:
        if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
            chunks = []
            while True:
                size = int(self.rfile.readline().strip().split(b";")[0], 16)
                if size == 0:
                    while self.rfile.readline().strip():
                        pass
                    break
                chunks.append(self.rfile.read(size))
                self.rfile.readline()
            return b"".join(chunks)
        n = int(self.headers.get("Content-Length") or 0)
        return self.rfile.read(n) if n else b""

    def _json_body(self) -> dict:
        return json.loads(self._raw) if self._raw else {}

    def _send(self, status: int, body: bytes = b"", headers: dict | None = None, head: bool = False) -> None:
        self.send_response(status)
        headers = dict(headers or {})
        headers.setdefault("Content-Type", "application/json")
        headers.setdefault("Content-Length", str(len(body)))
        for k, v in headers.items():
            self.send_header(k, v)
        self.end_headers()
        if body and not head:
            self.wfile.write(body)

    def _send_json(self, obj, status: int = 200) -> None:
        self._send(status, json.dumps(obj).encode())

    def _dispatch(self, method: str) -> None:
        parts = urlsplit(self.path)
        path, query = unquote(parts.path), parse_qs(parts.query)
        # Always drain the body first: an error answered before reading it would desync the keep-alive stream.
        self._raw = self._body()
        with self.fake.lock:
            self.fake.calls.append((method, parts.path))
        try:
            self._route(method, path, query)
        except HubError as e:
            headers = {"X-Error-Message": e.message}
            if e.code:
                headers["X-Error-Code"] = e.code
            body = json.dumps(e.body if e.body is not None else {"error": e.message}).encode()
            self._send(e.status, body, headers, head=(method == "HEAD"))
        except Exception as e:  # a bug in the fake: answer 500 rather than hanging the client
            self._send(500, json.dumps({"error": f"fake hub error: {e!r}"}).encode())

    def do_GET(self) -> None:
        self._dispatch("GET")

    def do_HEAD(self) -> None:
        self._dispatch("HEAD")

    def do_POST(self) -> None:
        self._dispatch("POST")

    def do_DELETE(self) -> None:
        self._dispatch("DELETE")

    def do_PUT(self) -> None:
        self._dispatch("PUT")

    # --------------------------------------------------------------------------------------------- routing
    def _repo(self, repo_type: str, repo_id: str) -> Repo:
        repo = self.fake.repos.get((repo_type, repo_id))
        if repo is None:
            raise HubError(404, f"Repository {repo_type}s/{repo_id} not found", "RepoNotFound")
        return repo

    def _commit(self, repo: Repo, revision: str) -> Commit:
        commit = repo.resolve(revision)
        if commit is None:
            raise HubError(404, f"Invalid rev id: {unquote(revision)}", "RevisionNotFound")
        return commit

    def _authorized(self) -> bool:
        return self.headers.get("Authorization", "").startswith("Bearer ")

    def _route(self, method: str, path: str, query: dict) -> None:
        seg = [s for s in path.split("/") if s != ""]
        # resolve: /{id}/resolve/{rev}/{path} or /{datasets|spaces}/{id}/resolve/{rev}/{path}
        if "resolve" in seg and (method in ("GET", "HEAD")) and seg[0] != "api":
            repo_type = "model"
            if seg[0] in ("datasets", "spaces"):
                repo_type, seg = seg[0][:-1], seg[1:]
            i = seg.index("resolve")
            if i == 0 or len(seg) < i + 3:
                raise HubError(404, "bad resolve url")
            repo_id, revision, filename = "/".join(seg[:i]), seg[i + 1], "/".join(seg[i + 2 :])
            return self._resolve(method, repo_type, repo_id, revision, filename)
        if not seg or seg[0] != "api":
            raise HubError(404, f"no route for {method} {path}")
        seg = seg[1:]
        if seg == ["whoami-v2"] and method == "GET":
            if not self._authorized():
                raise HubError(401, "Invalid credentials in Authorization header")
            return self._send_json(
                {
                    "type": "user",
                    "name": USER,
                    "fullname": "Fake Tester",
                    "orgs": [],
                    "auth": {"type": "access_token", "accessToken": {"displayName": "fake", "role": "write"}},
                }
            )
        if seg == ["repos", "create"] and method == "POST":
            return self._create_repo(self._json_body())
        if seg == ["repos", "delete"] and method == "DELETE":
            return self._delete_repo(self._json_body())
        if seg == ["validate-yaml"] and method == "POST":
            return self._validate_yaml(self._json_body())
        if len(seg) >= 3 and seg[0] in ("models", "datasets", "spaces"):
            repo_type = seg[0][:-1]
            repo_id = "/".join(seg[1:3])
            rest = seg[3:]
            return self._repo_api(method, repo_type, repo_id, rest, query)
        raise HubError(404, f"no route for {method} {path}")

    # ------------------------------------------------------------------------------------------ endpoints
    def _create_repo(self, body: dict) -> None:
        name, org = body.get("name"), body.get("organization")
        repo_type = body.get("type") or "model"
        if not name or repo_type not in REPO_TYPES:
            raise HubError(400, "bad create request")
        repo_id = f"{org or USER}/{name}"
        url = self.fake.url_for(repo_type, repo_id)
        private = bool(body.get("private")) or body.get("visibility") == "private"
        with self.fake.lock:
            if (repo_type, repo_id) in self.fake.repos:
                raise HubError(409, "You already created this repo", body={"error": "repo exists", "url": url})
            self.fake.repos[(repo_type, repo_id)] = Repo(repo_type, repo_id, private=private)
        self._send_json({"url": url, "name": repo_id, "id": repo_id})

    def _delete_repo(self, body: dict) -> None:
        repo_type = body.get("type") or "model"
        repo_id = f"{body.get('organization') or USER}/{body.get('name')}"
        with self.fake.lock:
            if self.fake.repos.pop((repo_type, repo_id), None) is None:
                raise HubError(404, f"Repository {repo_id} not found", "RepoNotFound")
        self._send_json({})

    def _validate_yaml(self, body: dict) -> None:
        content = body.get("content") or ""
        errors = []
        if content.startswith("---"):
            end = content.find("\n---", 3)
            if end < 0:
                errors.append({"message": "unterminated YAML front matter"})
            else:
                try:
                    import yaml

                    meta = yaml.safe_load(content[3:end])
                    if meta is not None and not isinstance(meta, dict):
                        errors.append({"message": "YAML front matter must be a mapping"})
                except Exception as e:  # noqa: BLE001
                    errors.append({"message": f"invalid YAML: {e}"})
        if errors:
            raise HubError(400, "Invalid metadata", body={"errors": errors, "warnings": []})
        self._send_json({"errors": [], "warnings": []})

    def _repo_api(self, method: str, repo_type: str, repo_id: str, rest: list[str], query: dict) -> None:
        with self.fake.lock:
            repo = self._repo(repo_type, repo_id)
            if not rest or (rest[0] == "revision" and method == "GET"):
                revision = "/".join(rest[1:]) if rest else "main"
                return self._info(repo, self._commit(repo, revision))
            op, arg = rest[0], "/".join(rest[1:])
            if op == "refs" and method == "GET":
                return self._send_json(
                    {
                        "branches": [
                            {"name": b, "ref": f"refs/heads/{b}", "targetCommit": s} for b, s in repo.branches.items()
                        ],
                        "tags": [{"name": t, "ref": f"refs/tags/{t}", "targetCommit": s} for t, s in repo.tags.items()],
                        "converts": [],
                        "pullRequests": [],
                    }
                )
            if op == "tree" and method == "GET":
                revision, _, sub = arg.partition("/")
                commit = self._commit(repo, revision)
                recursive = query.get("recursive", ["false"])[0].lower() in ("1", "true")
                return self._send_json(self._tree(commit, sub.strip("/"), recursive))
            if op == "paths-info" and method == "POST":
                commit = self._commit(repo, arg)
                form = parse_qs(self._raw.decode())
                paths = [p.strip("/") for p in form.get("paths", [])]
                tree = {e["path"]: e for e in self._tree(commit, "", True)}
                return self._send_json([tree[p] for p in paths if p in tree])
            if op == "commits" and method == "GET":
                commit = self._commit(repo, arg or "main")
                return self._send_json(
                    [
                        {
                            "id": c.sha,
                            "title": c.title,
                            "message": c.message,
                            "date": c.date,
                            "authors": [{"user": USER}],
                        }
                        for c in repo.history(commit.sha)
                    ]
                )
            if op == "preupload" and method == "POST":
                self._commit(repo, arg)
                files = self._json_body().get("files", [])
                return self._send_json(
                    {
                        "files": [
                            {"path": f["path"], "uploadMode": "regular", "shouldIgnore": False, "oid": None}
                            for f in files
                        ]
                    }
                )
            if op == "commit" and method == "POST":
                return self._commit_files(repo, arg, self._raw)
            if op == "branch" and method == "POST":
                if arg in repo.branches:
                    raise HubError(409, f"Branch {arg} already exists")
                start = (self._json_body().get("startingPoint")) or "main"
                repo.branches[arg] = self._commit(repo, start).sha
                return self._send_json({})
            if op == "branch" and method == "DELETE":
                if arg not in repo.branches:
                    raise HubError(404, f"Branch {arg} not found", "RevisionNotFound")
                del repo.branches[arg]
                return self._send_json({})
            if op == "tag" and method == "POST":
                tag = self._json_body().get("tag")
                if not tag:
                    raise HubError(400, "missing tag")
                if tag in repo.tags:
                    raise HubError(409, f"Tag {tag} already exists")
                repo.tags[tag] = self._commit(repo, arg).sha
                return self._send_json({})
            if op == "tag" and method == "DELETE":
                if arg not in repo.tags:
                    raise HubError(404, f"Tag {arg} not found", "RevisionNotFound")
                del repo.tags[arg]
                return self._send_json({})
        raise HubError(404, f"no route for {method} {repo_type}s/{repo_id}/{'/'.join(rest)}")

    def _info(self, repo: Repo, commit: Commit) -> None:
        siblings = [{"rfilename": p, "size": len(b)} for p, b in sorted(commit.files.items())]
        self._send_json(
            {
                "id": repo.repo_id,
                "_id": hashlib.md5(repo.repo_id.encode()).hexdigest()[:24],
                "author": repo.repo_id.split("/")[0],
                "sha": commit.sha,
                "private": repo.private,
                "gated": False,
                "disabled": False,
                "downloads": 0,
                "likes": 0,
                "tags": [],
                "createdAt": repo.created_at,
                "lastModified": commit.date,
                "siblings": siblings,
            }
        )

    @staticmethod
    def _tree(commit: Commit, sub: str, recursive: bool) -> list[dict]:
        prefix = f"{sub}/" if sub else ""
        entries: dict[str, dict] = {}
        for p, data in sorted(commit.files.items()):
            if not p.startswith(prefix):
                continue
            rel = p[len(prefix) :].split("/")
            depth_limit = len(rel) if recursive else 1
            for d in range(1, min(len(rel), depth_limit + 1)):  # the folders on the way
                folder = prefix + "/".join(rel[:d])
                entries.setdefault(folder, {"type": "directory", "oid": git_blob_sha(folder.encode()), "path": folder})
            if len(rel) <= depth_limit:
                entries[p] = {"type": "file", "oid": git_blob_sha(data), "size": len(data), "path": p}
        if sub and not entries and sub not in commit.files:
            raise HubError(404, f"{sub} does not exist", "EntryNotFound")
        return list(entries.values())

    def _commit_files(self, repo: Repo, revision: str, raw: bytes) -> None:
        revision = unquote(revision)
        if revision not in repo.branches:
            if repo.resolve(revision) is None:
                raise HubError(404, f"Invalid rev id: {revision}", "RevisionNotFound")
            raise HubError(400, f"Can only commit to a branch, not {revision}")
        head = repo.commits[repo.branches[revision]]
        files = dict(head.files)
        title, message = "", ""
        for line in raw.splitlines():
            if not line.strip():
                continue
            item = json.loads(line)
            key, value = item["key"], item["value"]
            if key == "header":
                title, message = value.get("summary", ""), value.get("description", "")
                parent = value.get("parentCommit")
                if parent and parent != head.sha:
                    raise HubError(412, f"parentCommit {parent} is not the head of {revision}")
            elif key == "file":
                content = value["content"]
                data = base64.b64decode(content) if value.get("encoding") == "base64" else content.encode()
                files[value["path"]] = data
            elif key == "deletedFile":
                if files.pop(value["path"], None) is None:
                    raise HubError(404, f"{value['path']} does not exist", "EntryNotFound")
            elif key == "deletedFolder":
                prefix = value["path"].rstrip("/") + "/"
                for p in [p for p in files if p.startswith(prefix)]:
                    del files[p]
            elif key == "lfsFile":
                raise HubError(400, "the fake hub only accepts regular files (preupload never asks for LFS)")
            else:
                raise HubError(400, f"unknown commit operation {key!r}")
        commit = Commit(_new_sha(), files, head.sha, title, message)
        repo.commits[commit.sha] = commit
        repo.branches[revision] = commit.sha
        url = f"{self.fake.url_for(repo.repo_type, repo.repo_id)}/commit/{commit.sha}"
        self._send_json({"commitOid": commit.sha, "commitUrl": url, "pullRequestUrl": None, "success": True})

    def _resolve(self, method: str, repo_type: str, repo_id: str, revision: str, filename: str) -> None:
        with self.fake.lock:
            repo = self._repo(repo_type, repo_id)
            commit = self._commit(repo, revision)
            data = commit.files.get(filename)
        if data is None:
            raise HubError(404, f"Entry not found: {filename}", "EntryNotFound")
        headers = {
            "Content-Type": "application/octet-stream",
            "X-Repo-Commit": commit.sha,
            "ETag": f'"{git_blob_sha(data)}"',
            "Accept-Ranges": "bytes",
        }
        status, body = 200, data
        rng = self.headers.get("Range", "")
        if rng.startswith("bytes=") and method == "GET":
            start_s, _, end_s = rng[6:].partition("-")
            start = int(start_s or 0)
            end = int(end_s) if end_s else len(data) - 1
            body = data[start : end + 1]
            status = 206
            headers["Content-Range"] = f"bytes {start}-{end}/{len(data)}"
        headers["Content-Length"] = str(len(body))
        self._send(status, body, headers, head=(method == "HEAD"))
