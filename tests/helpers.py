"""Small helpers shared by the tests."""


def decision_windows(ds, n):
    """The first ``n`` decision windows of ``ds.test`` (tracks without one are passed over)."""
    out = []
    for tr in ds.test:
        try:
            out.append(tr.window(tr.info["decision_time"]))
        except ValueError:
            continue
        if len(out) == n:
            break
    return out
