"""``labkit dashboard``: the Streamlit app shipped with the package, loopback unless authentication is set up.

Loopback (127.0.0.1) is the default. ``--host ADDRESS`` for any other address refuses to start
without authentication configured, one of:

- ``--auth oidc`` (the default when the secrets file has an ``[auth]`` table): Streamlit's
  ``st.login`` with the identity provider in ``.streamlit/secrets.toml``;
- ``--auth proxy --trusted-header NAME``: a reverse proxy authenticates and sends the user name in
  header NAME; labkit trusts that header only from the proxy's address (``--trusted-proxy``,
  default loopback: the proxy on this machine), never from any other client.

The signed-in name is what catalog history records as "who".
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from labkit.cli._common import fail as _fail
from labkit.identity import check_serving, secrets_file

__all__ = ["add_parsers", "run_dashboard", "app_path"]



#: an uploaded .gz or .xlsx may expand to this many times the upload cap (OWASP: cap decompression)
DECOMPRESSION_FACTOR = 5


def add_parsers(sub) -> None:
    """Add the ``dashboard`` command to the subparsers ``sub``."""
    dsh = sub.add_parser("dashboard", help="start the Streamlit dashboard",
                         description="Start the labkit dashboard (the Streamlit app installed with labkit) on "
                                     "127.0.0.1. Uploaded logs are stored, read-only and content-addressed, "
                                     "under the data folder (LABKIT_DATA or ./labkit-data). Any other --host "
                                     "needs authentication: --auth oidc (st.login, [auth] in "
                                     ".streamlit/secrets.toml) or --auth proxy --trusted-header NAME.")
    dsh.add_argument("--sample", action="store_true", help="open with the bundled sample run already processed")
    dsh.add_argument("--port", type=int, default=8501, help="port (default 8501)")
    dsh.add_argument("--host", "--address", dest="host", default="127.0.0.1", metavar="ADDRESS",
                     help="address to listen on (default 127.0.0.1; anything else needs --auth)")
    dsh.add_argument("--auth", choices=("none", "oidc", "proxy"), default=None,
                     help="sign-in: oidc (Streamlit st.login, provider in the secrets file), proxy (a trusted "
                          "header from a reverse proxy), none (loopback only). Default: oidc when the secrets "
                          "file has an [auth] table, else none")
    dsh.add_argument("--secrets", metavar="FILE",
                     help="Streamlit secrets file (default: ./.streamlit/secrets.toml, else "
                          "~/.streamlit/secrets.toml)")
    dsh.add_argument("--trusted-header", metavar="NAME",
                     help="with --auth proxy: the header carrying the signed-in user name (e.g. X-Forwarded-User)")
    dsh.add_argument("--trusted-proxy", metavar="ADDRESS", action="append", default=[],
                     help="with --auth proxy: the proxy's address, the only client whose header is trusted "
                          "(repeatable; default: loopback, a proxy on this machine)")
    dsh.add_argument("--data", metavar="DIR", help="data folder (default: LABKIT_DATA or ./labkit-data)")
    dsh.add_argument("--max-upload-mb", type=float, default=200.0, help="largest accepted upload (default 200)")


def app_path() -> Path | None:
    """The Streamlit app: ``labkit/app/`` of an installed wheel, else the checkout's ``app/``."""
    pkg = Path(__file__).resolve().parents[1]
    for candidate in (pkg / "app" / "streamlit_app.py", pkg.parent / "app" / "streamlit_app.py"):
        if candidate.exists():
            return candidate
    return None


def run_dashboard(args) -> int:
    """``labkit dashboard``: start the Streamlit app (loopback unless authentication is set up)."""
    import subprocess

    app = app_path()
    if app is None:
        return _fail("the dashboard app is not installed with this labkit (labkit/app/streamlit_app.py); "
                     "reinstall labkit")
    try:
        import streamlit  # noqa: F401
    except ImportError:
        return _fail("the dashboard needs streamlit: pip install streamlit plotly")
    secrets = secrets_file(args.secrets)
    mode, refusal = check_serving(args.host, args.auth, secrets, args.trusted_header)
    if refusal:
        return _fail(refusal)
    env = dict(os.environ, LABKIT_MAX_UPLOAD_MB=f"{args.max_upload_mb:g}", LABKIT_AUTH=mode)
    # an upload may expand (.gz, .xlsx) to at most DECOMPRESSION_FACTOR x the upload cap, unless set
    env.setdefault("LABKIT_MAX_DECOMPRESSED_MB", f"{DECOMPRESSION_FACTOR * args.max_upload_mb:g}")
    if mode == "proxy":
        env.update(LABKIT_TRUSTED_HEADER=args.trusted_header, LABKIT_TRUSTED_PROXIES=",".join(args.trusted_proxy))
    if args.sample:
        env["LABKIT_PRELOAD_SAMPLE"] = "1"
    if args.data:
        env["LABKIT_DATA"] = args.data
    # app/launch.py: `streamlit run` of the app, after the pages' warm-up (before the server serves)
    cmd = [sys.executable, str(app.with_name("launch.py")), "--server.port", str(args.port),
           "--server.address", args.host, "--server.headless", "true", "--browser.gatherUsageStats", "false",
           "--server.maxUploadSize", f"{max(1, int(args.max_upload_mb + 0.999))}", "--client.toolbarMode", "minimal"]
    if secrets is not None:
        cmd += ["--secrets.files", str(secrets)]
    busy = port_in_use(args.host, args.port)
    if busy:
        return _fail(busy)
    print(f"labkit dashboard on http://{args.host}:{args.port}  (sign-in: {mode}; Ctrl+C to stop)", flush=True)
    # its own process group: a terminal's Ctrl+C reaches labkit alone, which passes it on once
    return serve(subprocess.Popen(cmd, env=env, process_group=0))


def _bind_fails(host: str, port: int) -> bool:
    """True when ``host:port`` cannot be listened on (as the server binds it, with SO_REUSEADDR)."""
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (OSError, UnicodeError):
        return False  # an address the server itself will refuse with its own message
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(address)
        except OSError:
            return True
    return False


def port_in_use(host: str, port: int) -> str | None:
    """``"port 8501 is in use: use --port 8502"`` (the next port free on ``host``), or None when it is free."""
    if not 0 < port < 65536:
        return f"--port {port}: not a port; expected 1 to 65535"
    if not _bind_fails(host, port):
        return None
    free = next((p for p in range(port + 1, min(port + 100, 65536)) if not _bind_fails(host, p)), None)
    return f"port {port} is in use: use --port {free if free is not None else 'N'}"


#: the signals ``labkit dashboard`` passes on to the Streamlit server, so that stopping labkit stops it
#: (SIGHUP: a closed terminal, whose hang-up does not reach the server in its own process group)
FORWARDED_SIGNALS = ("SIGTERM", "SIGINT", "SIGHUP")


def serve(child) -> int:
    """Wait for the server process ``child``, passing SIGTERM and SIGINT on to it; its exit status.

    A child ended by a signal gives 128 + the signal number, as a shell reports it.
    """
    import signal

    def forward(signum, _frame):
        if child.poll() is None:
            child.send_signal(signum)

    import threading

    previous = {}
    if threading.current_thread() is threading.main_thread():  # handlers can be set only there
        for name in FORWARDED_SIGNALS:
            number = getattr(signal, name, None)
            if number is not None:
                previous[number] = signal.signal(number, forward)
    try:
        status = child.wait()
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    return 128 - status if status < 0 else status
