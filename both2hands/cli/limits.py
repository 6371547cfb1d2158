"""The numeric and text options the commands share, checked before any work is done.

Each check raises ``CommandError`` naming the flag, what was expected and what was given; the
limits are listed in docs/data-formats.md ("Limits").
"""

from __future__ import annotations

import math

from both2hands.cli.common import CommandError
from both2hands.config import HAND_NAMES, MAX_GUIDANCE, check_timing_temperature

__all__ = [
    "MAX_FRAMES",
    "MAX_SAMPLES",
    "MAX_SEED",
    "check_count",
    "check_guidance_option",
    "check_seed",
    "check_text_option",
    "check_timing_temperature_option",
    "when_option",
]

MAX_SEED = 2**63 - 1
"""The largest sampling seed: torch generators take 64-bit signed seeds."""

MAX_FRAMES = 18_000
"""The longest text-only result (``--frames``): ten minutes at 30 fps."""

MAX_SAMPLES = 256
"""The most samples one request may ask for (``--num-samples``)."""


def check_seed(value: int, flag: str = "--seed") -> None:
    """Raise ``CommandError`` unless ``value`` is a seed in [0, ``MAX_SEED``]."""
    if not 0 <= value <= MAX_SEED:
        raise CommandError(f"{flag} must be a whole number in [0, 2**63 - 1], got {value}.")


def check_count(value: int | None, flag: str, low: int = 1, high: int | None = None) -> None:
    """Raise ``CommandError`` unless ``value`` (None: not given) lies in [low, high]."""
    if value is None:
        return
    if value < low:
        raise CommandError(f"{flag} must be at least {low}, got {value}.")
    if high is not None and value > high:
        raise CommandError(f"{flag} must be at most {high}, got {value}.")


def check_guidance_option(value: float | None, flag: str = "--guidance") -> None:
    """Raise ``CommandError`` unless a guidance scale (None: the model's) is a finite number in
    (0, ``MAX_GUIDANCE``]."""
    if value is not None and not (math.isfinite(value) and 0 < value <= MAX_GUIDANCE):
        raise CommandError(
            f"{flag} must be a number above 0 and at most {MAX_GUIDANCE:g} (1: no guidance), "
            f"got {value}."
        )


def check_timing_temperature_option(
    value: float | None, flag: str = "--timing-temperature"
) -> None:
    """Raise ``CommandError`` unless a timing temperature (None: the model's) is a number in
    [0, ``MAX_TIMING_TEMPERATURE``]."""
    if value is not None:
        try:
            check_timing_temperature(value, flag)
        except ValueError as error:
            raise CommandError(str(error)) from None


def when_option(values: list[str] | None, flag: str = "--when") -> dict[str, float] | None:
    """Return ``--when HAND=FRACTION`` options as ``{hand: fraction}`` (None when not given);
    raise ``CommandError`` for a malformed one, an unknown or repeated hand, or a fraction
    outside [0, 1]."""
    if not values:
        return None
    when: dict[str, float] = {}
    for value in values:
        hand, equals, number = value.partition("=")
        hand = hand.strip().lower()
        try:
            fraction = float(number)
        except ValueError:
            fraction = None
        if not equals or fraction is None or hand not in HAND_NAMES:
            raise CommandError(
                f"{flag} {value!r}: expected HAND=FRACTION with HAND left or right and FRACTION "
                "a number in [0, 1], e.g. --when right=0.2."
            )
        if not 0.0 <= fraction <= 1.0:
            raise CommandError(
                f"{flag} {value}: FRACTION must be in [0, 1] (0: the clip's start, 1: its end)."
            )
        if hand in when:
            raise CommandError(f"{flag} names the {hand} hand twice; give each hand once.")
        when[hand] = fraction
    return when


def check_text_option(value: str | None, flag: str = "--text") -> None:
    """Raise ``CommandError`` when a text option is not valid UTF-8 (argv bytes that are not
    UTF-8 reach Python as lone surrogates)."""
    if value is None:
        return
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as error:
        raise CommandError(
            f"{flag}: not valid UTF-8 (at character {error.start}); pass the text in UTF-8."
        ) from None
