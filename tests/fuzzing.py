"""Hypothesis strategies that build a valid user file and then break it, and the one property every
reader must keep: it returns a result, or raises the project's error base with one line; never
another exception, never a hang. Shared by the fuzz tests (tests/lite/test_fuzz.py, tests/test_fuzz_training.py)."""

import copy

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navseg_keras.lite.core.errors import UserError

FEW, MANY = 40, 400  # examples per reader: the default suite, the slow set
DEADLINE_MS = 5000  # a case slower than this fails: a reader that hangs is a bug

JUNK = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**12), 10**12) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=8)
EDGE_NUMBERS = st.sampled_from([0, -1, 1, 0.5, -0.0, 1e308, -1e308, float("nan"), float("inf"), 2**63, 10**9, "1"])


def _slots(document, parent=None, key=None):
    """Every (container, key) of a JSON-like document, the root as (None, None)."""
    yield parent, key
    children = document.items() if isinstance(document, dict) else enumerate(document) \
        if isinstance(document, list) else ()
    for child_key, child in list(children):
        yield from _slots(child, document, child_key)


@st.composite
def broken(draw, valid):
    """``valid`` (a JSON-like document) with one to three of its values deleted, replaced by junk or an
    edge number, or wrapped in a list: the shapes a hand-edited or half-written file takes."""
    document = copy.deepcopy(valid)
    for _ in range(draw(st.integers(1, 3))):
        slots = list(_slots(document))
        parent, key = draw(st.sampled_from(slots))
        action = draw(st.sampled_from(["delete", "junk", "edge", "wrap"]))
        current = document if parent is None else parent[key]
        replacement = (draw(JUNK) if action == "junk" else draw(EDGE_NUMBERS) if action == "edge"
                       else [current])
        if parent is None:
            if action != "delete":
                document = replacement
        elif action == "delete":
            del parent[key]
        else:
            parent[key] = replacement
    return document


@st.composite
def broken_bytes(draw, valid):
    """``valid`` bytes truncated, with bytes flipped, or with random bytes inserted."""
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["truncate", "flip", "insert"]))
        position = draw(st.integers(0, max(0, len(data) - 1)))
        if action == "truncate":
            del data[position:]
        elif action == "flip" and data:
            data[position] ^= draw(st.integers(1, 255))
        else:
            data[position:position] = draw(st.binary(min_size=1, max_size=16))
    return bytes(data)


def one_line_or_result(call, *args):
    """Calls ``call``: its result, or None when it raised the project's error base with one line."""
    try:
        return call(*args)
    except UserError as error:
        message = str(error)
        assert message and "\n" not in message, f"a multi-line or empty error: {message!r}"
        return None


def fuzz_tests(strategy, check, few=FEW, many=MANY, deadline_ms=DEADLINE_MS):
    """Two tests of ``check(case)`` over ``strategy``: ``few`` examples in the default suite, ``many`` in
    the slow set."""

    def make(examples):
        @settings(max_examples=examples, deadline=deadline_ms, derandomize=True,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                         HealthCheck.filter_too_much])
        @given(strategy)
        def test(case):
            check(case)

        test.__doc__ = check.__doc__
        return test

    return make(few), pytest.mark.slow(make(many))
