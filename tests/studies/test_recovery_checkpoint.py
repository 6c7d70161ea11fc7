"""``recovery_excursions``' checkpoint hooks (issue 29): ``on_chunk`` sees every draw once,
in units of at most ``chunk_size``; ``done`` draws are not computed again."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.errors import InputError
from bioloid.studies.draws import MonteCarloConfig
from bioloid.studies.recovery import recovery_excursions

CFG = MonteCarloConfig(samples=8, seed=3)
HORIZON = 0.2  # s: a short horizon, a cheap linear program (~0.03 s a draw)


def test_on_chunk_and_done_give_the_whole_run() -> None:
    whole = recovery_excursions(CFG, duration=HORIZON)
    assert not np.any(np.isnan(whole)) and np.all(whole > 0)  # every draw solved (inf: none can)
    seen: list[list[tuple[int, float]]] = []
    again = recovery_excursions(CFG, duration=HORIZON, chunk_size=3, on_chunk=seen.append)
    assert np.array_equal(again, whole)
    assert all(1 <= len(c) <= 3 for c in seen)
    assert sorted(i for c in seen for i, _ in c) == list(range(8))
    assert all(v == whole[i] for c in seen for i, v in c)
    # a done draw is returned as given (here a marker no draw has), never recomputed
    seen.clear()
    done = {0: -1.0, 5: -2.0}
    part = recovery_excursions(CFG, duration=HORIZON, done=done, on_chunk=seen.append)
    assert part[0] == -1.0 and part[5] == -2.0
    rest = [i for i in range(8) if i not in done]
    assert np.array_equal(part[rest], whole[rest])
    assert sorted(i for c in seen for i, _ in c) == rest
    # all done: nothing runs
    seen.clear()
    full = recovery_excursions(CFG, done=dict(enumerate(whole)), on_chunk=seen.append)
    assert np.array_equal(full, whole) and seen == []


@pytest.mark.parametrize(
    ("kw", "word"), [({"done": {8: 0.1}}, "sample 8"), ({"chunk_size": 0}, "chunk_size")]
)
def test_bad_checkpoint_arguments_are_refused(kw: dict[str, object], word: str) -> None:
    with pytest.raises(InputError, match=word):
        recovery_excursions(CFG, **kw)  # type: ignore[arg-type]
