"""Progress bars: plain, complete lines when the output is not a terminal; silent when disabled."""
import io

from dataio.progress import progress


def test_log_mode_writes_whole_lines_without_carriage_returns():
    out = io.StringIO()
    bar = progress(5, "sweep demo", initial=1, unit="ep", stream=out)
    for i in range(4):
        bar.set_postfix_str(f"episode {i} ok", refresh=False)
        bar.update(1)
    bar.close()
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text and text.endswith("\n")
    lines = text.splitlines()
    # one line when it starts, one when it ends; the updates in between come faster than LOG_INTERVAL_S
    assert len(lines) == 2, lines
    assert lines[0].startswith("sweep demo: 1/5 (20%)")
    assert lines[1].startswith("sweep demo: 5/5 (100%)") and lines[1].endswith("episode 3 ok")


def test_disabled_and_abandoned_bars_print_nothing(monkeypatch):
    out = io.StringIO()
    bar = progress(3, "quiet", stream=out, disable=True)
    bar.update(3)
    bar.close()
    monkeypatch.setenv("MSARNN_PROGRESS", "0")
    bar = progress(3, "env-silenced", stream=out)
    bar.update(1)
    bar.close()
    monkeypatch.delenv("MSARNN_PROGRESS")
    bar = progress(3, "abandoned", stream=out)  # its job raised: never closed
    n = len(out.getvalue())
    del bar
    assert out.getvalue()[n:] == "" and "quiet" not in out.getvalue() and "env-silenced" not in out.getvalue()
