"""Map entries (coopest/mapping/entries.py): the merge is a CRDT join, a cell's change is a
function of its claims, and fusing every entry equals the central batch estimate over all the
samples — the weighted least squares, and with the model error the generalised least squares
of the random-effects model solved densely (model.md §12); robust fusion against a per-source
enumeration of its definition (model.md §15)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopest.mapping.entries import (
    MAX_INFORMATION_PER_SAMPLE,
    NOT_SINCE,
    SOURCE_CAP,
    Entries,
    FusionModel,
    current,
    decay,
    entries,
    entry_weights,
    fuse,
    merge,
    no_entries,
    since_of_cells,
)

HALF_LIFE_S = 60.0
NOISE = 0.05  # sd of f per sample
KAPPA = NOISE**2  # the samples are weighted by 1/m² only: κ is the noise variance
EXACT = FusionModel(half_life_s=HALF_LIFE_S, model_sd=0.0)  # no model error


def visit_samples(
    seed: int, visits: int, claims: float = 0.0, sources: int = 4, restarts: float = 0.3
) -> list[dict]:
    """`visits` visits of 3 cells by `sources` sources, each with samples (time, φ, f) of
    f = θ_cell·φ + noise, θ = 1, 3, 9 by cell; a share `claims` of them claim a change, and a
    share `restarts` restart their data at a change alarm of the source's estimator (at sample
    `restart`: later versions hold less information than earlier ones, model.md §12)."""
    rng = np.random.default_rng(seed)
    out = []
    for v in range(visits):
        cell, source = int(rng.integers(3)), int(rng.integers(sources))
        count = int(rng.integers(1, 12))
        start = 0.1 * v
        phi = rng.uniform(0.01, 2.0, count)
        f = (1.0, 3.0, 9.0)[cell] * phi + rng.normal(0.0, NOISE, count)
        time = start + 0.01 * np.arange(1, count + 1)
        claim = bool(rng.random() < claims)
        restart = int(rng.integers(1, count)) if count > 1 and rng.random() < restarts else 0
        out.append({"cell": cell, "source": source, "start": start, "time": time, "phi": phi,
                    "f": f, "claim": claim, "restart": restart})  # fmt: skip
    return out


def kept(visit: dict, samples: str) -> np.ndarray:
    """The samples ("phi" or "f") a finished visit's entry holds: those from its restart on."""
    return visit[samples][visit["restart"] :]


def version(visit: dict, samples: int) -> Entries:
    """The entry of a visit after its first `samples` samples: the sums of those from its
    restart on, once the restart is among them."""
    kept = slice(visit["restart"] if samples > visit["restart"] else 0, samples)
    phi, f, time = visit["phi"][kept], visit["f"][kept], visit["time"]
    m2 = 1.0 + phi**2
    return entries(
        cell=[visit["cell"]], source=[visit["source"]], start=[visit["start"]],
        a=[np.sum(phi**2 / m2)], b=[np.sum(phi * f / m2)], kappa=[KAPPA], n=[samples],
        first=[time[0]], last=[time[samples - 1]], claim=[visit["claim"]],
    )  # fmt: skip


@st.composite
def maps(draw, pool: list[dict]):
    """A map: for some of the pool's visits, one version (a prefix of its samples)."""
    parts = [no_entries()]
    for visit in pool:
        if draw(st.booleans()):
            parts.append(version(visit, draw(st.integers(1, len(visit["phi"])))))
    return merge(*parts)


POOL = visit_samples(seed=3, visits=10, claims=0.4)


def assert_same(x: Entries, y: Entries) -> None:
    for name, a, b in zip(Entries._fields, x, y, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)


@given(maps(POOL))
def test_merge_is_idempotent(a):
    assert_same(merge(a, a), a)


@given(maps(POOL), maps(POOL))
def test_merge_is_commutative(a, b):
    assert_same(merge(a, b), merge(b, a))


@given(maps(POOL), maps(POOL), maps(POOL))
def test_merge_is_associative(a, b, c):
    assert_same(merge(merge(a, b), c), merge(a, merge(b, c)))


@given(maps(POOL), maps(POOL))
def test_merge_keeps_per_key_the_entry_with_more_samples(a, b):
    merged = merge(a, b)
    both = merge(a, no_entries()), merge(b, no_entries())
    for i in range(len(merged.cell)):
        key = (merged.cell[i], merged.source[i], merged.start[i])
        counts = [
            m.n[j]
            for m in both
            for j in range(len(m.cell))
            if (m.cell[j], m.source[j], m.start[j]) == key
        ]
        assert merged.n[i] == max(counts)


@given(
    st.lists(st.tuples(st.integers(0, len(POOL) - 1), st.integers(1, 11)), max_size=40),
    st.randoms(use_true_random=False),
)
def test_any_delivery_order_with_repeats_and_delays_gives_the_same_map(messages, random):
    """Messages are versions of the visits; a vehicle folds them into its map one by one in
    any order (repeats, an old version arriving after a newer one): same map, same fusion."""
    sent = [version(POOL[v], min(k, len(POOL[v]["phi"]))) for v, k in messages]
    arrived = sent + [random.choice(sent) for _ in range(len(sent) // 2)] if sent else []
    random.shuffle(arrived)
    held = no_entries()
    for message in arrived:
        held = merge(held, message)
    at_once = merge(no_entries(), *sent)
    assert_same(held, at_once)
    t = 5.0
    model = FusionModel(half_life_s=HALF_LIFE_S)
    for x, y in zip(fuse(held, t, model), fuse(at_once, t, model), strict=True):
        np.testing.assert_array_equal(x, y)


def newest_claims(e: Entries, cell: int) -> dict[int, float]:
    """Per source that claims a change of `cell` in `e`, its newest claim time, by enumeration."""
    newest: dict[int, float] = {}
    for c, source, start, claim in zip(e.cell, e.source, e.start, e.claim, strict=True):
        if c == cell and claim:
            newest[source] = max(newest.get(source, -math.inf), start)
    return newest


def brute_force_since(e: Entries, cell: int, needed: int = 2) -> float:
    """The `needed`-th newest of the sources' newest claim times in `cell`, by enumeration."""
    times = sorted(newest_claims(e, cell).values(), reverse=True)
    return times[needed - 1] if len(times) >= needed else NOT_SINCE


@pytest.mark.parametrize("needed", [2, 3, 4])
@given(m=maps(visit_samples(seed=8, visits=30, claims=0.3, sources=6)))
def test_a_cell_changes_when_enough_sources_claim_it(needed, m):
    cells, since = since_of_cells(m, needed)
    for cell in range(3):
        expected = brute_force_since(m, cell, needed)
        got = since[cells == cell][0] if cell in cells else NOT_SINCE
        assert got == expected
        kept = current(m, needed)
        mine = m.cell == cell
        assert np.count_nonzero(kept.cell == cell) == np.count_nonzero(mine & (m.start >= got))


@pytest.mark.parametrize("seed", range(5))
def test_fusing_every_entry_is_the_central_batch_estimate(seed):
    """Without model error and with a common κ, the weights are the information: θ̂ is the
    weighted batch least squares over all samples, each weighted by its visit's decay."""
    visits = visit_samples(seed, visits=40)
    t = 4.0 + seed
    fused = fuse(merge(*(version(v, len(v["phi"])) for v in visits)), t, EXACT)
    for i, cell in enumerate(fused.cell):
        mine = [v for v in visits if v["cell"] == cell]
        d = np.concatenate([np.full(len(kept(v, "phi")), 2 ** (-(t - v["time"][-1]) / HALF_LIFE_S))
                            for v in mine])  # fmt: skip
        phi = np.concatenate([kept(v, "phi") for v in mine])
        f = np.concatenate([kept(v, "f") for v in mine])
        w = d / (1.0 + phi**2)
        theta = np.sum(w * phi * f) / np.sum(w * phi**2)
        assert fused.theta[i] == pytest.approx(theta, rel=1e-9)
        assert fused.information[i] == pytest.approx(np.sum(w * phi**2), rel=1e-9)
        assert fused.sources[i] == len({v["source"] for v in mine})
        assert fused.newest[i] == max(v["time"][-1] for v in mine)
        assert abs(fused.theta[i] - (1.0, 3.0, 9.0)[cell]) < 4 * fused.sd[i]


@pytest.mark.parametrize("seed", range(3))
def test_with_model_error_the_fusion_is_the_random_effects_least_squares(seed):
    """f_i = (θ + u_k)·φ_i + e_i, Var e_i = κ·m_i², Var u_k = (ε·θ̄_k)², solved as one
    generalised least squares over every sample with its dense covariance (no decay); the
    variance 1/(XᵀΣ⁻¹X) scaled by the entries' dispersion max(1, Q/(K − 1))."""
    model = FusionModel(half_life_s=1e12, model_sd=0.05)
    visits = visit_samples(seed, visits=30)
    fused = fuse(merge(*(version(v, len(v["phi"])) for v in visits)), 10.0, model)
    for i, cell in enumerate(fused.cell):
        mine = [v for v in visits if v["cell"] == cell]
        blocks, x, y, theta_k, omega_k = [], [], [], [], []
        for v in mine:
            e = version(v, len(v["phi"]))
            theta, omega = entry_weights(e.a, e.b, e.kappa, e.n, model)
            tau = model.model_sd * np.clip(theta[0], model.theta_min, model.theta_max)
            phi = kept(v, "phi")
            blocks.append(np.diag(KAPPA * (1.0 + phi**2)) + tau**2 * np.outer(phi, phi))
            x.append(phi)
            y.append(kept(v, "f"))
            theta_k.append(theta[0])
            omega_k.append(omega[0])
        size = sum(len(b) for b in blocks)
        cov = np.zeros((size, size))
        at = 0
        for b in blocks:
            cov[at : at + len(b), at : at + len(b)] = b
            at += len(b)
        x, y = np.concatenate(x), np.concatenate(y)
        solved = np.linalg.solve(cov, np.column_stack([x, y]))
        information = x @ solved[:, 0]
        gls = (x @ solved[:, 1]) / information
        assert fused.theta[i] == pytest.approx(gls, rel=1e-9)
        q = sum(w * (t - gls) ** 2 for t, w in zip(theta_k, omega_k, strict=True))
        dispersion = max(1.0, q / (len(mine) - 1)) if len(mine) > 1 else 1.0
        assert fused.sd[i] == pytest.approx(math.sqrt(dispersion / information), rel=1e-6)


def test_implausible_entries_weigh_nothing():
    model = FusionModel()
    a = np.array([100.0, 100.0, 100.0, 100.0, 100.0, 100.0])
    b = np.array([-1.0, 0.75, 30.0, 4.0, 4.0, 4.0]) * a  # θ = −1, 0.75 (noise), 30, 4, 4, 4
    kappa = np.array([4.0, 4.0, 4.0, 4.0, -0.1, 4.0])  # noise sd √(4/100) = 0.2; κ < 0
    n = np.array([10, 10, 10, 10, 10, 0])  # none of 100 from no sample
    _, omega = entry_weights(a, b, kappa, n, model)
    np.testing.assert_array_equal(omega > 0, [False, True, False, True, False, False])
    assert omega[3] == pytest.approx(1.0 / (0.04 + (0.02 * 4.0) ** 2))
    at_most = np.array([MAX_INFORMATION_PER_SAMPLE * 3, MAX_INFORMATION_PER_SAMPLE * 3 + 1])
    _, omega = entry_weights(at_most, 4.0 * at_most, np.ones(2), np.full(2, 3), model)
    np.testing.assert_array_equal(omega > 0, [True, False])
    fused = fuse(entries(cell=[0, 0], source=[0, 1], start=[0.0, 0.0], a=[5.0, 1e9],
                         b=[20.0, 4e9], kappa=[1.0, 1.0], n=[50, 50], first=[0.0, 0.0],
                         last=[1.0, 1.0]), 1.0, model)  # fmt: skip
    assert fused.information[0] == pytest.approx(5.0 * decay(1.0, 1.0, model.half_life_s))


def brute_force_robust(e: Entries, t: float, model: FusionModel) -> dict[int, tuple]:
    """Per cell (I, W, T, U, weighing entries) of the robust fusion (model.md §15), source by
    source in plain Python: None for a cell with fewer than 2F + 1 sources."""
    e = current(e, model.claims_needed)
    theta, omega = entry_weights(e.a, e.b, e.kappa, e.n, model)
    d = decay(t, e.last, model.half_life_s)
    out: dict[int, tuple | None] = {}
    for cell in sorted(set(e.cell.tolist())):
        per: dict[int, list[float]] = {}
        for k in np.flatnonzero((e.cell == cell) & (omega > 0)):
            s = per.setdefault(int(e.source[k]), [0.0] * 5)
            for j, x in enumerate((d[k] * e.a[k], d[k] * omega[k], d[k] * omega[k] * theta[k],
                                   d[k] * omega[k] * theta[k] ** 2, 1.0)):  # fmt: skip
                s[j] += x
        f = model.trim_sources
        if len(per) < 2 * f + 1:
            out[cell] = None
            continue
        weights = sorted(s[1] for s in per.values())
        cap = SOURCE_CAP * weights[(len(weights) - 1) // 2]
        votes = {src: min(s[1], cap) for src, s in per.items()}
        estimate = {src: s[2] / s[1] for src, s in per.items()}
        ranked = sorted(per, key=lambda src: (estimate[src], src))
        total, run, median = sum(votes.values()), 0.0, None
        for src in ranked:
            run += votes[src]
            if median is None and run >= total / 2 * (1 - 1e-12):
                median = estimate[src]
        far = sorted(per, key=lambda src: (abs(estimate[src] - median), src), reverse=True)
        kept = far[f:]
        out[cell] = tuple(
            sum(per[src][j] * (votes[src] / per[src][1] if 0 < j < 4 else 1.0) for src in kept)
            for j in range(5)
        )
    return out


ROBUST_POOL = visit_samples(seed=11, visits=36, claims=0.2, sources=7)


@pytest.mark.parametrize("trim", [1, 2])
@settings(deadline=None)  # the first example compiles the kernel
@given(m=maps(ROBUST_POOL))
def test_robust_fusion_is_its_definition_source_by_source(trim, m):
    model = FusionModel(half_life_s=HALF_LIFE_S, trim_sources=trim)
    t = 6.0
    fused = fuse(m, t, model)
    expected = brute_force_robust(m, t, model)
    assert fused.cell.tolist() == sorted(expected)
    for i, cell in enumerate(fused.cell):
        if expected[cell] is None:
            assert not fused.fusable[i] and fused.information[i] == 0
            assert np.isnan(fused.theta[i])
            continue
        information, w, tt, u, count = expected[cell]
        assert fused.fusable[i]
        assert fused.information[i] == pytest.approx(information, rel=1e-9)
        assert fused.theta[i] == pytest.approx(tt / w, rel=1e-9)
        q = max(u - tt * tt / w, 0.0)
        dispersion = max(1.0, q / (count - 1)) if count > 1 else 1.0
        assert fused.sd[i] == pytest.approx(math.sqrt(dispersion / w), rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("liars", [1, 2])
def test_trimming_keeps_liars_claiming_dry_on_the_ice_out_of_the_cell(liars):
    """Five honest sources on ice (θ = 9, noisy) and F liars claiming dry (θ = 1) with the
    largest plausible information: with F = liars the fused θ̂ stays within the honest
    ones' range; without trimming the liars pull it towards dry."""
    rng = np.random.default_rng(liars)
    honest_a = rng.uniform(20.0, 200.0, 5)
    honest_theta = 9.0 + rng.normal(0.0, 0.3, 5)
    lie_a = np.full(liars, 20_000.0)
    a = np.concatenate([honest_a, lie_a])
    theta = np.concatenate([honest_theta, np.ones(liars)])
    k = len(a)
    e = entries(cell=np.zeros(k), source=np.arange(k), start=np.zeros(k), a=a, b=theta * a,
                kappa=np.ones(k), n=np.full(k, 1000), first=np.zeros(k),
                last=np.ones(k))  # fmt: skip
    plain = fuse(e, 1.0, FusionModel())
    robust = fuse(e, 1.0, FusionModel(trim_sources=liars))
    assert honest_theta.min() <= robust.theta[0] <= honest_theta.max()
    assert plain.theta[0] < 0.5 * honest_theta.min()  # the liars win the plain fusion


def test_old_entries_weigh_less_by_the_half_life():
    a = version(visit_samples(1, 1)[0], 5)._replace(cell=np.array([0]), last=np.array([0.0]))
    b = a._replace(source=np.array([9]), b=a.b * 2.0, last=np.array([HALF_LIFE_S]))
    fused = fuse(merge(a, b), HALF_LIFE_S, EXACT)
    # weights 1/2 (one half-life old) and 1: θ̂ = (½·θ + 1·2θ)/(½ + 1)
    theta = a.b[0] / a.a[0]
    assert fused.theta[0] == pytest.approx((0.5 * theta + 2.0 * theta) / 1.5, rel=1e-12)
