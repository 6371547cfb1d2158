"""Time the text denoiser's decoder at inference: nn.TransformerDecoder vs decoder_inference.

The shipped model's text decoder on a batch like the protocol's guided sampling (128 rows, 150
frames + the prefix token, 64 words + the null slot), with and without padded frames; prints
seconds per call for each path and their largest difference on real frames.

Usage: python scripts/bench_text_decoder.py [--checkpoint DIR] [--batch 128] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import torch

from both2hands.checkpoint import load_model_folder
from both2hands.models.layers import decoder_inference
from both2hands.pipeline import DEFAULT_MODEL_PATH


def _seconds(call, repeats: int) -> float:
    call()
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    model = load_model_folder(args.checkpoint or DEFAULT_MODEL_PATH)
    denoiser = model.networks["text_denoiser"].eval()
    decoder, width = denoiser.transformer, denoiser.config.latent_dim
    generator = torch.Generator().manual_seed(0)
    frames, words = model.config.window + 1, denoiser.config.text_tokens + 1
    sequence = torch.randn(args.batch, frames, width, generator=generator)
    memory = torch.randn(args.batch, words, width, generator=generator)
    word_padding = torch.zeros(args.batch, words, dtype=torch.bool)
    word_padding[:, 20:] = True
    frame_padding = torch.zeros(args.batch, frames, dtype=torch.bool)
    frame_padding[:, 120:] = True
    print(f"threads={torch.get_num_threads()} batch={args.batch} frames={frames} words={words}")
    with torch.inference_mode():
        for label, padding in (("padded frames", frame_padding), ("no padded frames", None)):
            reference = decoder(
                sequence, memory, tgt_key_padding_mask=padding, memory_key_padding_mask=word_padding
            )
            fast = decoder_inference(decoder, sequence, memory, padding, word_padding)
            real = torch.ones_like(frame_padding) if padding is None else ~padding
            difference = (reference - fast)[real].abs().max().item()
            torch_s = _seconds(
                lambda padding=padding: decoder(
                    sequence,
                    memory,
                    tgt_key_padding_mask=padding,
                    memory_key_padding_mask=word_padding,
                ),
                args.repeats,
            )
            fast_s = _seconds(
                lambda padding=padding: decoder_inference(
                    decoder, sequence, memory, padding, word_padding
                ),
                args.repeats,
            )
            print(
                f"{label}: nn.TransformerDecoder {torch_s:.3f} s, decoder_inference {fast_s:.3f} s "
                f"({torch_s / fast_s:.2f}x), max |difference| {difference:.1e}"
            )


if __name__ == "__main__":
    main()
