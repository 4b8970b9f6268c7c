"""DecPOMDP and TIDecPOMDP: validation errors name the entry; TI flattening is exact."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.models import DecPOMDP, ModelError, TIDecPOMDP
from decpomdp.models.joint import component_table, n_joint


def random_stochastic(rng, shape):
    x = rng.random(shape) + 0.05
    return x / x.sum(axis=-1, keepdims=True)


def random_flat(rng, n_actions=(2, 2), n_obs=(2, 2), S=3):
    A, Z = n_joint(n_actions), n_joint(n_obs)
    return dict(
        n_actions=n_actions,
        n_observations=n_obs,
        T=random_stochastic(rng, (A, S, S)),
        O=random_stochastic(rng, (A, S, Z)),
        R=rng.normal(size=(A, S)),
        b0=random_stochastic(rng, (S,)),
        discount=0.9,
    )


def random_ti(rng, n_actions, n_local, n_obs, local_obs=True, exceptions=0):
    A, S, Z = n_joint(n_actions), n_joint(n_local), n_joint(n_obs)
    local_T = tuple(random_stochastic(rng, (a, x, x)) for a, x in zip(n_actions, n_local))
    kwargs = dict(
        local_T=local_T,
        n_observations=n_obs,
        R=rng.normal(size=(A, S)),
        b0=random_stochastic(rng, (S,)),
        discount=0.9,
    )
    if local_obs:
        kwargs["local_O"] = tuple(
            random_stochastic(rng, (a, x, z)) for a, x, z in zip(n_actions, n_local, n_obs)
        )
    else:
        kwargs["O"] = random_stochastic(rng, (A, S, Z))
    if exceptions:
        states = rng.choice(S, size=exceptions, replace=False)
        kwargs["exception_states"] = states
        kwargs["exception_T"] = random_stochastic(rng, (exceptions, A, S))
    return TIDecPOMDP(**kwargs)


def test_valid_model_is_immutable():
    m = DecPOMDP(**random_flat(np.random.default_rng(0)))
    assert m.n_agents == 2 and m.n_states == 3 and m.n_joint_actions == 4
    with pytest.raises(ValueError):
        m.T[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        m.discount = 0.5


def test_row_sum_error_names_action_and_state():
    kw = random_flat(np.random.default_rng(1))
    kw["T"] = kw["T"].copy()
    kw["T"][3, 1, 0] += 0.01
    kw["action_names"] = (("x", "y"), ("p", "q"))
    with pytest.raises(ModelError, match=r"T\[a=3 \(y q\), s=1 \(s1\)\] sums to 1\.01"):
        DecPOMDP(**kw)


def test_negative_probability_and_nan_are_named():
    kw = random_flat(np.random.default_rng(2))
    O = kw["O"].copy()
    O[1, 2, 0] = -O[1, 2, 0]
    with pytest.raises(ModelError, match=r"O\[a=1.*s'=2.*negative"):
        DecPOMDP(**{**kw, "O": O})
    R = kw["R"].copy()
    R[0, 1] = np.nan
    with pytest.raises(ModelError, match=r"R\[a=0, s=1\] is nan"):
        DecPOMDP(**{**kw, "R": R})


def test_shape_errors_and_validation_switch():
    kw = random_flat(np.random.default_rng(3))
    with pytest.raises(ModelError, match=r"O has shape \(4, 3, 3\), expected \(4, 3, 4\)"):
        DecPOMDP(**{**kw, "O": kw["O"][:, :, :3]})
    bad = kw["T"] * 2
    with pytest.raises(ModelError):
        DecPOMDP(**{**kw, "T": bad})
    model = DecPOMDP(**{**kw, "T": bad, "validate": False})  # explicit opt-out
    assert model.T.sum() == pytest.approx(2 * kw["T"].sum())


def test_no_silent_renormalisation():
    kw = random_flat(np.random.default_rng(4))
    T = kw["T"].copy()
    T[0, 0] *= 1 + 5e-7  # within tolerance: kept exactly as given
    m = DecPOMDP(**{**kw, "T": T})
    assert np.array_equal(m.T, T)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.integers(1, 3), min_size=1, max_size=3),
    st.integers(0, 2**31 - 1),
    st.booleans(),
    st.integers(0, 2),
)
def test_ti_flatten_is_the_product_with_exceptions(n_actions, seed, local_obs, n_exc):
    rng = np.random.default_rng(seed)
    n = len(n_actions)
    n_local = tuple(int(x) for x in rng.integers(1, 4, size=n))
    n_obs = tuple(int(x) for x in rng.integers(1, 3, size=n))
    n_exc = min(n_exc, n_joint(n_local))
    ti = random_ti(rng, tuple(n_actions), n_local, n_obs, local_obs, n_exc)
    flat = ti.flatten()
    # independent construction, entry by entry from the definition
    a_table, x_table, z_table = (
        component_table(n_actions),
        component_table(n_local),
        component_table(n_obs),
    )
    exc = {int(x): e for e, x in enumerate(ti.exception_states)}
    for a, ac in enumerate(a_table):
        for x, xc in enumerate(x_table):
            for y, yc in enumerate(x_table):
                if x in exc:
                    expected = ti.exception_T[exc[x], a, y]
                else:
                    expected = 1.0
                    for k in range(n):
                        expected *= ti.local_T[k][ac[k], xc[k], yc[k]]
                assert flat.T[a, x, y] == expected
            if local_obs:
                for z, zc in enumerate(z_table):
                    expected = 1.0
                    for k in range(n):
                        expected *= ti.local_O[k][ac[k], xc[k], zc[k]]
                    assert flat.O[a, x, z] == expected
    # the factored backup equals the flat one
    V = rng.normal(size=ti.n_states)
    np.testing.assert_allclose(ti.expected_next(V), flat.T @ V, rtol=1e-12, atol=1e-12)
    # the flat model is itself valid
    DecPOMDP(
        n_actions=flat.n_actions,
        n_observations=flat.n_observations,
        T=flat.T,
        O=flat.O,
        R=flat.R,
        b0=flat.b0,
        discount=flat.discount,
    )


def test_ti_validation_names_local_entry():
    rng = np.random.default_rng(5)
    ti = random_ti(rng, (2, 2), (2, 3), (2, 2))
    P = ti.local_T[1].copy()
    P[1, 2] = [0.5, 0.5, 0.5]
    with pytest.raises(ModelError, match=r"local_T\[1\]\[a=1.*x=2.*sums to 1\.5"):
        TIDecPOMDP(
            local_T=(ti.local_T[0], P),
            n_observations=(2, 2),
            R=ti.R,
            b0=ti.b0,
            discount=0.9,
            local_O=ti.local_O,
        )
    with pytest.raises(ModelError, match="exactly one of O"):
        TIDecPOMDP(local_T=ti.local_T, n_observations=(2, 2), R=ti.R, b0=ti.b0, discount=0.9)


def test_writeable_arrays_are_copied_read_only_ones_shared():
    kw = random_flat(np.random.default_rng(6))
    T = kw["T"].copy()
    m = DecPOMDP(**{**kw, "T": T})
    T[0, 0, 0] = 99.0  # the caller's array changes, the model's does not
    assert m.T[0, 0, 0] != 99.0 and m.T is not T
    frozen = kw["T"].copy()
    frozen.flags.writeable = False
    assert DecPOMDP(**{**kw, "T": frozen}).T is frozen


@pytest.mark.parametrize("make", ["flat", "ti", "robot-grid"])
def test_with_discount_copies_once_and_shares_the_arrays(make):
    """Every model's with_discount (one replace_discount): the model itself at its own
    discount or None, else a copy at the new one (the flat and TI models share their arrays)."""
    from decpomdp.problems import load

    rng = np.random.default_rng(3)
    model = {
        "flat": lambda: DecPOMDP(**random_flat(rng)),
        "ti": lambda: random_ti(rng, (2, 2), (2, 3), (2, 2)),
        "robot-grid": lambda: load("robot-grid:agents=2"),
    }[make]()
    assert model.with_discount(None) is model
    assert model.with_discount(model.discount) is model
    other = model.with_discount(0.5)
    assert type(other) is type(model) and other.discount == 0.5 and model.discount != 0.5
    if make == "robot-grid":
        np.testing.assert_array_equal(other.local_T, model.local_T)
    else:
        assert other.R is model.R and other.b0 is model.b0  # read-only: shared, not copied
    assert other.content_hash() != model.content_hash()
    assert other.with_discount(model.discount).content_hash() == model.content_hash()


def test_unnamed_agents_get_default_names_per_agent():
    rng = np.random.default_rng(4)
    flat = DecPOMDP(**random_flat(rng, n_actions=(2, 3), n_obs=(2, 1)))
    ti = random_ti(rng, (2, 3), (2, 2), (2, 1))
    for model in (flat, ti):
        assert model.action_names == (("a0", "a1"), ("a0", "a1", "a2"))
        assert model.observation_names == (("o0", "o1"), ("o0",))
