"""The MiniLM encoder's own BERT forward pass and tokenizer against ``transformers``."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from both2hands.text import MiniLmTextEncoder
from both2hands.text.minilm import _model_folder

TEXTS = [
    "make a fist",
    "Wave with the LEFT hand, then point!",
    "spread the fingers of both hands wide and keep them still for a while",
    "naïve café: déjà vu — 東京 ok?",
    "x",
]


@pytest.fixture(scope="module")
def reference():
    transformers = pytest.importorskip("transformers")
    folder = _model_folder()
    tokenizer = transformers.AutoTokenizer.from_pretrained(folder, local_files_only=True)
    model = transformers.AutoModel.from_pretrained(folder, local_files_only=True)
    return tokenizer, model.eval()


def test_token_ids_and_embeddings_match_transformers(reference) -> None:
    tokenizer, model = reference
    ours = MiniLmTextEncoder()
    expected_ids = tokenizer(TEXTS, add_special_tokens=True)["input_ids"]
    assert ours._token_ids(TEXTS) == expected_ids
    padded = tokenizer.pad({"input_ids": expected_ids}, return_tensors="pt")
    with torch.inference_mode():
        hidden = model(**padded).last_hidden_state
    mask = padded["attention_mask"].unsqueeze(-1).float()
    pooled = torch.nn.functional.normalize((hidden * mask).sum(1) / mask.sum(1), dim=-1)
    torch.testing.assert_close(ours.encode(TEXTS), pooled, atol=2e-6, rtol=0)
    tokens = ours.encode_tokens(TEXTS, 8)
    for row, ids in enumerate(expected_ids):
        count = min(len(ids), 8)
        torch.testing.assert_close(
            tokens[row, 1 : 1 + count], hidden[row, :count], atol=2e-5, rtol=0
        )
        assert torch.all(tokens[row, 1 + count :] == 0)


def test_encoder_does_not_import_transformers() -> None:
    code = (
        "import sys; from both2hands.text import build_text_encoder; "
        "e = build_text_encoder('minilm'); v = e.encode(['make a fist']); "
        "print('transformers' in sys.modules, 'torch._dynamo' in sys.modules, tuple(v.shape))"
    )
    output = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert output == "False False (1, 384)"
