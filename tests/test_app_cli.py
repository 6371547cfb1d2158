"""``both2hands app`` on the command line, without starting a server: bad flags and a missing
Gradio give one line and exit status 2 (these run whether or not the app extra is installed)."""

from __future__ import annotations

import sys

import pytest

from both2hands.cli import main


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


def test_without_gradio_the_command_names_the_extra(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "gradio", None)  # makes `import gradio` raise ImportError
    monkeypatch.delitem(sys.modules, "both2hands.app", raising=False)
    assert main(["app"]) == 2
    assert capsys.readouterr().err == (
        "both2hands app: error: the web app needs Gradio (gradio is missing): "
        "pip install 'both2hands[app]'.\n"
    )
