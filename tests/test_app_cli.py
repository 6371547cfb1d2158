"""``both2hands app`` on the command line, without starting a server: bad flags and a missing
Gradio give one line and exit status 2 (these run whether or not the app extra is installed)."""

from __future__ import annotations

import os
import socket
import sys
import tempfile

import pytest

from both2hands.cli import main


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--port", "0"], "both2hands app: error: --port must be 1 to 65535, got 0."),
        (
            ["--max-upload-mb", "0"],
            "both2hands app: error: --max-upload-mb must be above 0, got 0.0.",
        ),
    ],
)
def test_bad_flags_give_one_line(argv, expected, capsys) -> None:
    assert main(["app", *argv]) == 2
    assert capsys.readouterr().err == expected + "\n"


def test_without_gradio_the_command_names_the_extra(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setitem(sys.modules, "gradio", None)  # makes `import gradio` raise ImportError
    monkeypatch.delitem(sys.modules, "both2hands.app", raising=False)
    monkeypatch.delenv("GRADIO_TEMP_DIR", raising=False)
    assert main(["app", "--port", str(_free_port())]) == 2
    assert capsys.readouterr().err == (
        "both2hands app: error: the web app needs the app extra (gradio is missing): "
        "pip install 'both2hands[app]'.\n"
    )
    assert "GRADIO_TEMP_DIR" not in os.environ  # set for Gradio's import only, then restored
    assert not list(tmp_path.glob("both2hands-app-*"))  # its temporary folder is removed


def test_a_port_in_use_is_refused_before_the_model_loads(capsys) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["app", "--port", str(port), "--checkpoint", "no/such/model"]) == 2
    assert capsys.readouterr().err == (
        f"both2hands app: error: --host 127.0.0.1 --port {port}: cannot listen there "
        "(Address already in use); pick another --port, or --host 127.0.0.1.\n"
    )
