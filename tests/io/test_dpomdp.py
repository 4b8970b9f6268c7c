"""The ``.dpomdp`` reader and writer: bundled files, Dec-Tiger, overriding, round trips, errors."""

from __future__ import annotations

import gzip
import os
import pickle
import stat
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from decpomdp.errors import ModelError, ParseError
from decpomdp.io import (
    ModelFileNotFoundError,
    ParseWarning,
    expected_reward,
    parse_dpomdp,
    read_dpomdp,
    read_model,
    write_dpomdp,
)
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import joint_index
from decpomdp.problems.dectiger import dec_tiger

#: Sizes read by hand from each file's header: agents, states, actions and observations per agent.
SIZES = {
    "2generals.dpomdp": (2, 2, (2, 2), (2, 2)),
    "Grid3x3corners.dpomdp": (2, 81, (5, 5), (9, 9)),
    "GridSmall.dpomdp": (2, 16, (5, 5), (2, 2)),
    "Mars.dpomdp": (2, 256, (6, 6), (8, 8)),
    "boxPushingUAI07.dpomdp": (2, 100, (4, 4), (5, 5)),
    "broadcastChannel.dpomdp": (2, 4, (2, 2), (2, 2)),
    "dectiger.dpomdp": (2, 2, (3, 3), (2, 2)),
    "dectiger_skewed.dpomdp": (2, 2, (3, 3), (2, 2)),
    "example.dpomdp": (2, 2, (3, 2), (2, 2)),
    "fireFighting_2_3_3.dpomdp": (2, 432, (3, 3), (2, 2)),
    "fireFighting_2_4_3.dpomdp.gz": (2, 2025, (4, 4), (2, 2)),
    "oneDoor_2_7_0.20_0.00_0_2.dpomdp": (2, 65, (4, 4), (2, 2)),
    "prisoners.dpomdp": (2, 1, (2, 2), (2, 2)),
    "recycling.dpomdp": (2, 4, (3, 3), (2, 2)),
    "relay4.dpomdp": (2, 4, (3, 3), (3, 3)),
}
#: Files whose round trip takes more than a few seconds (run with DECPOMDP_SLOW=1).
SLOW = {"fireFighting_2_4_3.dpomdp.gz"}
ARRAYS = ("T", "O", "R", "R_next", "R_obs", "b0")


def load(path, **kw):
    """Read a bundled file (the syntax-only example without validation, its warnings silenced)."""
    validate = "example" not in os.fspath(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParseWarning)
        return read_model(path, validate=validate, **kw)


def assert_same(m1: DecPOMDP, m2: DecPOMDP) -> None:
    for what in ARRAYS:
        a, b = getattr(m1, what), getattr(m2, what)
        assert (a is None) == (b is None), what
        if a is not None:
            assert np.array_equal(a, b), what
    assert m1.discount == m2.discount
    assert (m1.n_actions, m1.n_observations) == (m2.n_actions, m2.n_observations)


def test_the_size_table_covers_every_file(problems_dir):
    files = {p.name for p in problems_dir.iterdir() if p.name.endswith((".dpomdp", ".gz"))}
    assert files == set(SIZES)


@pytest.mark.parametrize("name", sorted(SIZES))
def test_every_file_loads_with_its_header_sizes(problems_dir, name):
    model = load(problems_dir / name)
    agents, states, actions, observations = SIZES[name]
    assert model.n_agents == agents
    assert model.n_states == states
    assert model.n_actions == actions
    assert model.n_observations == observations
    A, Z = int(np.prod(actions)), int(np.prod(observations))
    assert model.T.shape == (A, states, states)
    assert model.O.shape == (A, states, Z)
    assert model.R.shape == (A, states)
    assert model.name == name.split(".dpomdp")[0]


def test_dec_tiger_from_file_equals_the_built_in_one(problems_dir):
    model = read_dpomdp(problems_dir / "dectiger.dpomdp")
    reference = dec_tiger()
    for what in ("T", "R", "b0"):
        assert np.array_equal(getattr(model, what), getattr(reference, what)), what
    np.testing.assert_array_equal(model.O, reference.O)
    assert model.discount == reference.discount == 1.0
    assert model.state_names == reference.state_names
    assert model.action_names == reference.action_names
    assert model.observation_names == reference.observation_names
    assert model.R_next is None and model.R_obs is None


def test_dec_tiger_skewed_start(problems_dir):
    model = read_dpomdp(problems_dir / "dectiger_skewed.dpomdp")
    assert np.array_equal(model.b0, [0.8, 0.2])


def test_start_forms(problems_dir):
    assert np.array_equal(read_dpomdp(problems_dir / "broadcastChannel.dpomdp").b0, [0, 0, 0, 1])
    relay = read_dpomdp(problems_dir / "relay4.dpomdp")  # start include: l2_r2
    assert np.array_equal(relay.b0, [0, 0, 0, 1])
    fire = read_dpomdp(problems_dir / "fireFighting_2_3_3.dpomdp")  # start include: 27 states
    assert np.count_nonzero(fire.b0) == 27
    assert np.allclose(fire.b0[fire.b0 > 0], 1 / 27)


def test_end_state_rewards_are_kept_only_where_files_use_them(problems_dir):
    fire = read_dpomdp(problems_dir / "fireFighting_2_3_3.dpomdp")  # R: * : * : s' : * : r
    assert fire.R_next is not None and fire.R_obs is None
    np.testing.assert_allclose(fire.R, np.einsum("asy,asy->as", fire.T, fire.R_next))
    mars = read_dpomdp(problems_dir / "Mars.dpomdp")  # R: a : s : * : * : r only
    assert mars.R_next is None and mars.R_obs is None


# -- example.dpomdp: overriding, by hand ------------------------------------------------


@pytest.fixture(scope="module")
def example(problems_dir):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = read_dpomdp(problems_dir / "example.dpomdp", validate=False)
    return model, [w for w in caught if issubclass(w.category, ParseWarning)]


def test_example_header(example):
    model, _ = example
    assert model.state_names == ("state-one", "s2")
    assert model.action_names == (("agent1-a1", "a12", "a13"), ("a0", "a1"))
    assert model.observation_names == (("o0", "o1"), ("hear-left", "hear-right"))
    assert np.array_equal(model.b0, [1.0, 0.0])  # start exclude: s2


def test_example_transitions_follow_the_last_entry(example):
    T = example[0].T
    ja = lambda a1, a2: joint_index((a1, a2), (3, 2))  # noqa: E731
    # "T: * * : * : * : 0.5" overrides "T: a12 1 : s2 : 0.4 0.6"; then later entries win
    assert np.array_equal(T[ja(0, 0)], [[0.11111, 0.88888], [0.5, 0.5]])
    assert np.array_equal(T[1], [[0.123, 0.876], [0.5, 0.5]])  # "T: 1 : 0 :" is joint index 1
    assert np.array_equal(T[2], np.eye(2))  # "T: 2 :" identity
    # "T: 3 :" matrix overrides "T: 1 1 : 0 : 1 : 0.33333" (joint action 3 = (a12, 1))
    assert np.array_equal(T[ja(1, 1)], [[0.2222, 0.2233], [0.2244, 0.2255]])
    assert np.all(T[4:] == 0.5)


def test_example_observations_follow_the_last_entry(example):
    O = example[0].O
    ja = lambda a1, a2: joint_index((a1, a2), (3, 2))  # noqa: E731
    jo = lambda o1, o2: joint_index((o1, o2), (2, 2))  # noqa: E731
    assert np.all(O[ja(0, 0)] == 0.9)  # "O: 0 0 : * : * : 0.9"
    assert np.all(O[ja(0, 1)] == 0.25)  # "O: * 1 : uniform" overrides the two single entries
    # "O: 1 0 : 1 : * hear-right : 0.0225": the wildcard covers both observations of agent 0
    assert O[ja(1, 0), 1, jo(0, 1)] == O[ja(1, 0), 1, jo(1, 1)] == 0.0225
    assert O[ja(1, 0), 1, jo(0, 0)] == 0.25
    assert np.array_equal(O[ja(1, 1), 1], [0.1, 0.1, 0.1, 0.6])  # the last row entry
    assert np.all(O[ja(1, 1), 0] == 0.25)  # "O: * 1 : uniform" overrides "state-one" entries
    assert O[ja(2, 0), 0, jo(0, 1)] == 0.1275


def test_example_rewards(example):
    model, _ = example
    ja = lambda a1, a2: joint_index((a1, a2), (3, 2))  # noqa: E731
    M = np.array([[4.3, 34.2, 253, 12], [5.3, 2352, 2.3, 1.2]])  # "R: * : s2 :" matrix
    assert model.R_obs is not None and model.R_next is not None
    assert np.array_equal(model.R_obs[ja(0, 0), 1], M)
    assert np.all(model.R_obs[ja(0, 0), 0] == -50)
    assert np.all(model.R_obs[ja(1, 0), 1] == -2)  # "R: a12 0 : * : * : * : -2"
    assert np.all(model.R_obs[ja(1, 0), 0] == -100)  # then "R: 1 0: 0 : ..." overrides s=0
    assert np.all(model.R_obs[ja(2, 1), 1] == 9)
    # R = sum_s' T sum_z O r, with the file's unnormalised O (0.9 everywhere for (0, 0))
    assert model.R[ja(0, 0), 1] == pytest.approx(0.5 * 0.9 * M[0].sum() + 0.5 * 0.9 * M[1].sum())
    assert model.R[ja(1, 0), 1] == pytest.approx(-2 * (0.25 + 0.0225 + 0.25 + 0.0225))


def test_example_out_of_range_entries_warn_without_validation(example, problems_dir):
    _, caught = example
    lines = sorted(int(str(w.message).split(":")[1]) for w in caught)
    assert lines == [199, 262, 270, 273]  # "T: 1 2", "R: * : 1 : 3", "R: 0 2", "R: 1 2"
    with pytest.raises(ParseError) as info:
        read_dpomdp(problems_dir / "example.dpomdp")
    assert (info.value.line, info.value.column) == (199, 6)
    assert "out of range" in info.value.message


# -- small snippets ------------------------------------------------------------------

HEADER = """agents: 2
discount: 0.9
values: reward
states: s-a s-b
start:
uniform
actions:
go stay
2
observations:
2
hl hr
"""
BODY = """T: * :
identity
O: * :
uniform
"""


@pytest.mark.parametrize(
    ("start", "b0"),
    [
        ("start include: 2 x", [0.5, 0, 0.5]),  # indices mixed with names
        ("start exclude: 0", [0, 0.5, 0.5]),
        ("start: y", [0, 1, 0]),
        ("start: 2", [0, 0, 1]),
        ("start: uniform", [1 / 3] * 3),
        ("start:\n0.2 0.3 0.5", [0.2, 0.3, 0.5]),
    ],
)
def test_start_distributions(start, b0):
    text = HEADER.replace("states: s-a s-b", "states: x y z").replace("start:\nuniform", start)
    model = parse_dpomdp(text + "T: * :\nidentity\nO: * :\nuniform\n")
    assert np.array_equal(model.b0, b0)


def test_cost_values_are_negated():
    text = HEADER.replace("reward", "cost") + BODY + "R: * : s-b : * : * : 3\n"
    model = parse_dpomdp(text)
    assert np.all(model.R[:, 1] == -3) and np.all(model.R[:, 0] == 0)


def test_agents_by_name_and_counts_on_one_line():
    text = HEADER.replace("agents: 2", "agents: left right") + BODY
    assert parse_dpomdp(text).n_agents == 2


def test_rewards_are_expected_after_the_whole_file_is_read():
    # R by end state comes before T: R must use the final T
    text = HEADER + "R: * : s-a : s-b : * : 10\n" + BODY + "T: go 0 : s-a :\n0.25 0.75\n"
    model = parse_dpomdp(text)
    assert model.R_next is not None and model.R_obs is None
    assert model.R[joint_index((0, 0), (2, 2)), 0] == 7.5
    assert model.R[joint_index((1, 0), (2, 2)), 0] == 0.0  # identity: never reaches s-b


def test_constant_reward_rows_do_not_create_observation_rewards():
    text = HEADER + BODY + "R: * : s-a : s-b :\n2 2 2 2\n"
    model = parse_dpomdp(text)
    assert model.R_obs is None and model.R_next is not None
    text = HEADER + BODY + "R: * : s-a : s-b :\n1 2 3 4\n"
    model = parse_dpomdp(text)
    assert model.R_obs is not None
    assert model.R[0, 0] == 0 and model.R_next[0, 0, 1] == pytest.approx(2.5)


def test_comments_blank_lines_and_crlf():
    text = "# a comment\n\n" + (HEADER + BODY).replace("\n", "  # note\r\n")
    model = parse_dpomdp(text)
    assert np.array_equal(model.T[0], np.eye(2))


def test_gzip_is_read_transparently(tmp_path, problems_dir):
    path = tmp_path / "tiger.dpomdp.gz"
    path.write_bytes(gzip.compress((problems_dir / "dectiger.dpomdp").read_bytes()))
    model = read_model(path)
    assert model.name == "tiger"
    assert_same(model, read_dpomdp(problems_dir / "dectiger.dpomdp"))


ERRORS = [
    # (text, line, column, part of the message)
    (HEADER + "T: * : s-a : s-b :\n", 13, 19, "expected a probability after ':'"),
    (HEADER + "T: * : foo : s-b : 0.5\n", 13, 8, "unknown state 'foo' (states: s-a, s-b)"),
    (HEADER + "T: * : s-a :\n0.1 0.2 0.7\n", 14, 1, "row has 3 numbers, expected 2"),
    (HEADER + "T: go jump : * : * : 0.5\n", 13, 7, "unknown action 'jump' of agent 1"),
    (HEADER + "T: 4 : * : * : 0.5\n", 13, 4, "joint action index 4 is out of range"),
    (HEADER + "T: * : * : * : 0.5x\n", 13, 16, "expected a probability, found '0.5x'"),
    (HEADER + "T: * : * : * : nan\n", 13, 16, "expected a probability, found 'nan'"),
    (HEADER + "T: go 0 :\n0.5 0.5\nO: * :\nuniform\n", 15, 1, "has 1 rows, expected 2"),
    (HEADER + "discount: 0.5\n", 13, 1, "duplicate 'discount:' (first given on line 2)"),
    (HEADER + "X: 1\n", 13, 1, "expected an entry 'T:', 'O:' or 'R:', found 'X:'"),
    ("agents: 2\nagents: 2\n", 2, 1, "duplicate 'agents:' (first given on line 1)"),
    (
        HEADER.replace("discount: 0.9\nvalues: reward", "values: reward\ndiscount: 0.9"),
        2,
        1,
        "expected 'discount:' here, found 'values:'",
    ),
    (HEADER.replace("values: reward\n", ""), 3, 1, "expected 'values:' here, found 'states:'"),
    ("agents: 2\ndiscount: 1\n", 3, 0, "missing 'values:'"),
    (HEADER.replace("go stay", "go go"), 8, 4, "duplicate name 'go'"),
    (HEADER.replace("start:\nuniform", "start:\n0.5"), 6, 1, "row has 1 numbers, expected 2"),
    (HEADER.replace("values: reward", "values: money"), 3, 9, "expected 'reward' or 'cost'"),
    (
        HEADER + "O: * : s-a : hl : 1\n",
        13,
        14,
        "or one observation per agent (2 agents), found 'hl'",
    ),
    (HEADER + "R: * : s-a : * : * : 1 : 2\n", 13, 24, "too many ':'"),
]


@pytest.mark.parametrize(("text", "line", "column", "message"), ERRORS)
def test_errors_name_line_column_and_what_was_expected(text, line, column, message):
    with pytest.raises(ParseError) as info:
        parse_dpomdp(text, path="snippet.dpomdp")
    error = info.value
    assert message in error.message
    assert (error.path, error.line, error.column) == ("snippet.dpomdp", line, column)
    assert str(error).startswith(f"snippet.dpomdp:{line}")
    assert pickle.loads(pickle.dumps(error)).message == error.message


def test_bad_bytes_are_parse_errors():
    with pytest.raises(ParseError) as info:
        parse_dpomdp((HEADER + "T: * : s-a \xff: s-b : 1\n").encode("latin-1"))
    assert (info.value.line, info.value.column) == (13, 12)
    with pytest.raises(ParseError, match="gzip"):
        parse_dpomdp(gzip.compress(HEADER.encode())[:-5])


def test_out_of_range_index_is_skipped_with_a_warning_without_validation():
    with pytest.warns(ParseWarning, match="out of range"):
        model = parse_dpomdp(HEADER + BODY + "T: 4 : * : * : 0.5\n", validate=False)
    assert np.array_equal(model.T[3], np.eye(2))


def test_an_invalid_model_is_a_model_error():
    with pytest.raises(ModelError, match="snippet.dpomdp"):
        parse_dpomdp(HEADER + "O: * :\nuniform\n", path="snippet.dpomdp")  # T is all zero


def test_read_model_suffixes_and_missing_files(tmp_path):
    with pytest.raises(ParseError, match=r"accepted: \.dpomdp, \.dpomdp\.gz, \.toi-dpomdp"):
        read_model(tmp_path / "model.pomdp")
    missing = tmp_path / "nothing.dpomdp"
    with pytest.raises(FileNotFoundError) as info:
        read_model(missing)
    assert isinstance(info.value, ParseError) and isinstance(info.value, ModelFileNotFoundError)
    assert str(missing) in str(info.value)


# -- writing ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(SIZES))
def test_round_trip_of_every_bundled_file(problems_dir, tmp_path, name):
    if name in SLOW and not os.environ.get("DECPOMDP_SLOW"):
        pytest.skip("slow round trip; set DECPOMDP_SLOW=1")
    model = load(problems_dir / name)
    path = tmp_path / name
    write_dpomdp(model, path)
    again = read_dpomdp(path, validate=False)
    assert_same(model, again)
    assert again.name == model.name
    assert again.state_names == model.state_names
    assert again.action_names == model.action_names
    assert again.observation_names == model.observation_names


def test_write_is_atomic_and_gzip_by_suffix(tmp_path, problems_dir):
    model = read_dpomdp(problems_dir / "dectiger.dpomdp")
    path = tmp_path / "out.dpomdp.gz"
    path.write_text("old")
    write_dpomdp(model, path)
    assert path.read_bytes()[:2] == b"\x1f\x8b"
    assert os.listdir(tmp_path) == ["out.dpomdp.gz"]  # no temporary file left behind
    assert_same(read_dpomdp(path), model)
    plain = tmp_path / "new.dpomdp"
    write_dpomdp(model, plain)
    assert stat.S_IMODE(plain.stat().st_mode) == 0o644
    assert plain.read_text().startswith("# dectiger")


def test_write_a_ti_model_flattens_it(tmp_path):
    from decpomdp.models import TIDecPOMDP

    P = np.array([[[0.5, 0.5], [0.0, 1.0]]])
    ti = TIDecPOMDP(
        local_T=(P, P),
        n_observations=(1, 1),
        R=np.arange(4.0)[None, :],
        b0=np.array([1.0, 0, 0, 0]),
        discount=0.9,
        local_O=(np.ones((1, 2, 1)), np.ones((1, 2, 1))),
    )
    write_dpomdp(ti, tmp_path / "ti.dpomdp")
    flat = read_dpomdp(tmp_path / "ti.dpomdp")
    assert_same(flat, ti.flatten())
    # joint state names ("x0 x1") are not identifiers: they are written sanitised
    assert flat.state_names == ("x0_x0", "x0_x1", "x1_x0", "x1_x1")


def test_round_trip_of_the_paper_grid(tmp_path):
    import decpomdp

    grid = decpomdp.load("paper-grid")  # TI, rewards by end state, names like "(0,0) (2,2)"
    write_dpomdp(grid, tmp_path / "grid.dpomdp")
    again = read_dpomdp(tmp_path / "grid.dpomdp")
    assert_same(again, grid.flatten())
    assert again.state_names[2] == "s0_0_0_2"
    assert again.action_names == grid.action_names


def _names(rng: np.random.Generator, prefix: str, count: int) -> tuple[str, ...]:
    return tuple(f"{prefix}{rng.integers(1000)}-{i}_x" for i in range(count))


def _distribution(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    p = rng.random(shape) * (rng.random(shape) < 0.7)  # some exact zeros
    p[..., 0] += 1e-3  # no all-zero row
    return p / p.sum(axis=-1, keepdims=True)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n_actions=st.lists(st.integers(1, 3), min_size=1, max_size=3),
    n_observations=st.data(),
    n_states=st.integers(1, 4),
    named=st.booleans(),
    rewards=st.sampled_from(["R", "R_next", "R_obs"]),
    seed=st.integers(0, 2**32 - 1),
)
def test_round_trip_of_random_models(n_actions, n_observations, n_states, named, rewards, seed):
    import tempfile

    rng = np.random.default_rng(seed)
    n = len(n_actions)
    n_obs = n_observations.draw(st.lists(st.integers(1, 3), min_size=n, max_size=n))
    A, Z, S = int(np.prod(n_actions)), int(np.prod(n_obs)), n_states
    T = _distribution(rng, (A, S, S))
    O = _distribution(rng, (A, S, Z))
    R_next = R_obs = None
    if rewards == "R":
        R = rng.normal(size=(A, S)) * (rng.random((A, S)) < 0.8)
    elif rewards == "R_next":
        R, R_next = expected_reward(T, O, R_next=rng.normal(size=(A, S, S)))
    else:
        R_obs = rng.normal(size=(A, S, S, Z))
        R, R_next = expected_reward(T, O, R_obs=R_obs)
    names = {}
    if named:
        names = dict(
            state_names=_names(rng, "s", S),
            action_names=tuple(_names(rng, "act", c) for c in n_actions),
            observation_names=tuple(_names(rng, "obs", c) for c in n_obs),
        )
    model = DecPOMDP(
        n_actions=n_actions,
        n_observations=n_obs,
        T=T,
        O=O,
        R=R,
        b0=_distribution(rng, (S,)),
        discount=float(rng.random()),
        R_next=R_next,
        R_obs=R_obs,
        name="random",
        **names,
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "random.dpomdp")
        write_dpomdp(model, path)
        again = read_dpomdp(path)
    assert_same(model, again)
    assert again.state_names == model.state_names
    assert again.action_names == model.action_names
    assert again.observation_names == model.observation_names
