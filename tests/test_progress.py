"""The progress bars of scenario runs and sweeps (fomav.progress), as a terminal shows them."""

from __future__ import annotations

import io

from fomav.progress import ProgressBar, progress_bar


def _stream(encoding: str) -> io.TextIOWrapper:
    return io.TextIOWrapper(io.BytesIO(), encoding=encoding, write_through=True)


def test_the_bar_shows_the_fraction_counts_and_postfix_and_is_erased_at_the_end() -> None:
    f = _stream("utf-8")
    bar = ProgressBar(25.1, "{n:.1f}/{total:.1f} s sim", file=f, interval=0.0)
    assert bar.line().startswith("  0%|          | 0.0/25.1 s sim [00:00")
    bar.update(20.0)
    bar.set_postfix_str("33.1x real time")
    assert bar.line() == " 80%|███████▉  | 20.0/25.1 s sim [00:00, 33.1x real time]"
    bar.update(10.0)  # past the total: full, not beyond
    assert bar.line().startswith("100%|██████████| 30.0/25.1 s sim")
    bar.close()
    shown = f.buffer.getvalue().decode()  # type: ignore[attr-defined]
    assert "20.0/25.1 s sim" in shown and shown.endswith("\r" + " " * len(bar.line()) + "\r")


def test_ascii_where_the_stream_cannot_encode_blocks_and_redraws_at_most_every_interval() -> None:
    f = _stream("ascii")
    bar = ProgressBar(3, "{n:.0f}/{total:.0f} runs", file=f, interval=60.0)
    bar.update(2)  # within the interval: not redrawn
    assert f.buffer.getvalue().decode().count("\r") == 1  # type: ignore[attr-defined]
    assert bar.line().startswith(" 67%|######6   | 2/3 runs [00:00")
    bar.close()
    assert progress_bar(3, "{n}", enabled=False) is None
