"""One resolver for every pair estimator: ``create_estimator(name)``, ``list_estimators(pattern, kind)``.

The name grammar (one meaning per name; weights and architectures live in
separate namespaces, as timm separates an architecture from its pretrained
tag)::

    fft, surf, orb, ...       a classical baseline (prgflow.baselines), kind "classical"
    px4flow                   the PX4Flow-style block matcher, kind "classical" (translation only)
    oracle                    the ground truth of a flight log, kind "oracle" (needs log=...)
    resnet4-t2s2-large        SHIPPED WEIGHTS by plain name (prgflow/pretrained/NAME), kind "network"
    runs/x, ./m.safetensors   a run folder or a .safetensors file (a path: it exists, holds a path
                              separator, starts with "." or ends with .safetensors), kind "network"
    arch:resnet4-t2s2-large   an ARCHITECTURE with seeded random weights (prgflow.models names), kind
    arch:resnet:large:Tx2,Sx2[:half]  "network", card.trained False: for speed, never for accuracy
    INNER+lk                  INNER (any of the above but the oracle, or INNER@RUNTIME) refined by
                              Lucas-Kanade (prgflow.refinement), kind "refined"
    NET@RUNTIME               network NET (shipped, path or arch:) exported and run under RUNTIME
                              (prgflow.deploy.runtimes: torch, ort-fp32, ort-int8, openvino-fp32, ...),
                              kind "runtime"; a shipped model that ships its ONNX graph runs as
                              NET@ort-fp32 from that graph (prgflow.shipped: no PyTorch, no export)
    FINE~COARSE[~...][@RUNTIME]  a cascade of networks (prgflow.estimators.cascade): FINE alone where it
                              aligns, else each COARSE first and FINE on the resampled pair; @RUNTIME
                              runs every member under RUNTIME; kind "cascade" (+lk refines it)

A plain name is never an architecture: ``resnet4-t2s2-large`` is the shipped
model, ``arch:resnet4-t2s2-large`` the untrained network of that shape.  Old
spellings kept with the meaning they had: ``ARCH:SIZE:WARPS[:half]`` (which no
weights name can collide with) means ``arch:ARCH:SIZE:WARPS[:half]`` here; the
deploy commands (:func:`prgflow.estimators.deploy_model.load_model`) also still read a
plain architecture name that no shipped model has as ``arch:NAME``.  Names are
checked in this order: the fixed words (baselines, px4flow, oracle), ``+lk``,
``~`` (a cascade), ``@RUNTIME``, ``arch:``, shipped weights, paths, the colon spelling.  An
unknown name is a :class:`~prgflow.errors.RegistryError` listing close matches.

Every result is a :class:`~prgflow.estimators.protocol.PairEstimator`
(``estimate(p1, p2) -> [N, 3]``, NaN rows = no estimate) with a card saying
what runs.  Heavy packages (torch, OpenCV, runtimes) load only when a name
that needs them is built.
"""

from __future__ import annotations

import difflib
import fnmatch
import os

from prgflow.errors import RegistryError
from prgflow.estimators.protocol import KINDS

REFINE_SUFFIX = "+lk"  # as prgflow.refinement.hybrid.REFINE_SUFFIX
CASCADE_SEP = "~"  # as prgflow.estimators.cascade.CASCADE_SEP
# The default estimator of prgflow fly / estimate / odometry / stream: the shipped ResNet4 large network, run from
# its shipped ONNX graph under ONNX Runtime (no PyTorch needed: prgflow.shipped), refined by Lucas-Kanade with the
# global ZNCC search (prgflow.refinement). "resnet4-t2s2-large" alone is the PyTorch network.
DEFAULT_ESTIMATOR = "resnet4-t2s2-large@ort-fp32+lk"
# The default network alone (prgflow estimate --no-refine, estimate_images(refine=False)): ResNet4 large where it
# aligns, else the two gamma2-trained networks first (docs/robustness.md: large motion). The refined default keeps
# the plain network as its start: the refinement's own global search does the cascade's job there.
DEFAULT_NETWORK = "resnet4-t2s2-large~vanilla4-t2s2-large-gamma2~vanilla4-t2s2-small-half-gamma2@ort-fp32"
RUNTIME_SEP = "@"
ARCH_PREFIX = "arch:"
FIXED = ("px4flow", "oracle")  # besides the classical baselines


class UnknownEstimatorError(RegistryError):
    """A name that no rule of the grammar resolves (the message lists close matches and the forms)."""


def create_estimator(
    name: str,
    *,
    log=None,
    device=None,
    seed: int = 0,
    refine_config=None,
    runtime_config=None,
    presmooth: bool = True,
):
    """The :class:`PairEstimator` called ``name`` (grammar in the module docstring).

    Keyword arguments, each used only by the kinds that take it:
    ``log`` the :class:`~prgflow.flightlog.FlightLog` of ``oracle``;
    ``device`` of a network (``None`` = CUDA when available, as
    :func:`prgflow.estimator.resolve_device`); ``seed`` of the random weights
    of ``arch:`` names; ``refine_config`` the
    :class:`~prgflow.refinement.HybridConfig` of ``+lk``; ``runtime_config``
    the :class:`~prgflow.deploy.runner.RuntimeConfig` of ``@RUNTIME``;
    ``presmooth`` whether a trained network (shipped, a path, or one under a
    runtime) blurs noisy pairs first (:mod:`prgflow.estimators.presmooth`,
    ``card.presmooth``); ``False`` feeds it the patches as given.
    """
    if not isinstance(name, str) or not name.strip():
        raise RegistryError(f"an estimator name must be a non-empty string, got {name!r}; see list_estimators()")
    name = name.strip()
    if not isinstance(presmooth, bool):
        raise RegistryError(f"presmooth must be True or False, got {presmooth!r}")
    opts = dict(log=log, device=device, seed=seed, refine_config=refine_config, runtime_config=runtime_config,
                presmooth=presmooth)
    return _build(name, opts)


def _build(name: str, opts: dict):
    from prgflow.estimators.classical import baseline_estimator, px4flow_estimator

    if name in _baseline_names():
        return baseline_estimator(name)
    if name == "px4flow":
        return px4flow_estimator()
    if name == "oracle":
        from prgflow.estimators.oracle import OracleEstimator

        return OracleEstimator(opts["log"])
    if name.endswith(REFINE_SUFFIX) and not os.path.exists(name):
        return _refined(name, opts)
    if CASCADE_SEP in name and not os.path.exists(name):
        return _cascade(name, opts)
    net, sep, runtime = name.rpartition(RUNTIME_SEP)
    if sep and not os.path.exists(name):
        return _runtime(name, net, runtime, opts)
    return _network(name, opts)


def _refined(name: str, opts: dict):
    from prgflow.estimators.refined import RefinedPairEstimator, refined_card
    from prgflow.refinement.hybrid import HybridConfig

    inner_name = name[: -len(REFINE_SUFFIX)]
    try:
        inner = _build(inner_name, opts) if inner_name != "oracle" and inner_name.strip() else None
    except RegistryError as err:
        raise RegistryError(f"cannot refine {inner_name!r}: {err}") from None
    if inner is None or inner.card.kind == "refined":
        raise RegistryError(f"cannot refine {inner_name!r}: refine a classical baseline, a network or NET@RUNTIME")
    cfg = opts["refine_config"] or HybridConfig()
    return RefinedPairEstimator(inner, refined_card(name, inner.card, cfg), cfg)


def _cascade(name: str, opts: dict):
    from prgflow.estimators.cascade import CascadeConfig, CascadeEstimator, cascade_card

    body, sep, runtime = name.rpartition(RUNTIME_SEP)
    if not sep or CASCADE_SEP in runtime:
        body, runtime = name, ""
    members = [m.strip() for m in body.split(CASCADE_SEP)]
    if len(members) < 2 or not all(members):
        raise RegistryError(f"{name!r}: a cascade is FINE{CASCADE_SEP}COARSE[{CASCADE_SEP}COARSE...][@RUNTIME], "
                            "two or more network names")
    for member in members:  # every name checked before any member loads (a network may need an extra)
        if kind_of(member) not in ("network", "runtime"):
            raise RegistryError(f"{name!r}: member {member!r} is a {kind_of(member)} estimator; a cascade is made of "
                                "networks (a shipped name, a path or arch:...)")
    built = []
    for member in members:
        full = f"{member}{RUNTIME_SEP}{runtime}" if runtime else member
        try:
            est = _build(full, opts)
        except RegistryError as err:
            raise RegistryError(f"{name!r}: member {member!r}: {err}") from None
        if est.card.kind not in ("network", "runtime"):
            raise RegistryError(f"{name!r}: member {member!r} is a {est.card.kind} estimator; a cascade is made of "
                                "networks (a shipped name, a path or arch:...)")
        built.append(est)
    cfg = CascadeConfig()
    return CascadeEstimator(built[0], tuple(built[1:]), cascade_card(name, built[0].card, tuple(c.card for c in built[1:]), cfg), cfg)


def _runtime(name: str, net_name: str, runtime: str, opts: dict):
    from prgflow.estimators.runtime import runtime_estimator, runtime_names

    known = runtime_names()
    if runtime not in known:
        close = difflib.get_close_matches(runtime, known, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise RegistryError(f"{name!r}: unknown runtime {runtime!r}{hint}; runtimes: {', '.join(known)}")
    if net_name in _baseline_names() or net_name in FIXED:
        raise RegistryError(f"{name!r}: {net_name!r} is not a network; only networks (a shipped name, a path or "
                            f"{ARCH_PREFIX}ARCHITECTURE) run under a runtime")
    from prgflow.shipped import GRAPH_RUNTIME, ships_graph

    if runtime == GRAPH_RUNTIME and ships_graph(net_name):  # checked (sha256) once, by the estimator
        from prgflow.estimators.runtime import shipped_graph_estimator

        return shipped_graph_estimator(name, net_name, opts["runtime_config"], _presmoothing(opts))
    net = _network(net_name, opts)
    return runtime_estimator(name, net, runtime, opts["runtime_config"])


def _network(name: str, opts: dict):
    from prgflow.estimators.network import pretrained_network

    if name.startswith(ARCH_PREFIX):
        return _architecture(name[len(ARCH_PREFIX):], name, opts)
    if name in _shipped_names() or _is_path(name):
        return pretrained_network(name, device=opts["device"], presmooth=_presmoothing(opts))
    if name.count(":") in (2, 3):  # the old ARCH:SIZE:WARPS[:half] spelling of arch:...
        return _architecture(name, name, opts)
    raise unknown_name(name)


def _presmoothing(opts: dict):
    from prgflow.estimators.presmooth import DEFAULT_PRESMOOTHING

    return DEFAULT_PRESMOOTHING if opts["presmooth"] else None


def _architecture(body: str, name: str, opts: dict):
    from prgflow.errors import ConfigError
    from prgflow.estimators.network import random_network
    from prgflow.models import spec_from_name

    if body.count(":") in (2, 3):
        arch, size, warps, *res = body.split(":")
        if res and res[0] != "half":
            raise ConfigError(f"{name!r}: the fourth field can only be 'half' (the 64 px variant)")
        resolution = 64 if res else 128
    else:
        try:
            spec = spec_from_name(body)
        except ConfigError:
            spec = None
        if spec is None or spec.name != body:  # exact round trip: a typo'd suffix is not an architecture
            from prgflow.models import list_models

            close = difflib.get_close_matches(body, list_models(), n=3)
            hint = f" (did you mean {', '.join(ARCH_PREFIX + c for c in close)}?)" if close else ""
            raise RegistryError(f"{name!r}: unknown architecture {body!r}{hint}; write arch:ARCHN-WARPS-SIZE[-half] "
                                "(prgflow.models.list_models) or arch:ARCH:SIZE:WARPS[:half]")
        arch, size, warps, resolution = spec.arch, spec.size, spec.warps, spec.resolution
    return random_network(arch, size, warps, resolution, name, seed=opts["seed"], device=opts["device"])


def _is_path(name: str) -> bool:
    return (os.sep in name or name.startswith(".") or name.endswith(".safetensors")
            or (os.altsep is not None and os.altsep in name) or os.path.exists(name))


def _baseline_names() -> list[str]:
    from prgflow.baselines import list_baselines

    return list_baselines()


def _shipped_names() -> list[str]:
    from prgflow.shipped import list_shipped

    return [m["name"] for m in list_shipped()]


def is_architecture_name(name: str) -> bool:
    """Whether ``name`` is a model-zoo architecture name (exact round trip of :func:`prgflow.models.spec_from_name`)."""
    from prgflow.errors import ConfigError
    from prgflow.models import spec_from_name

    try:
        return spec_from_name(name).name == name
    except ConfigError:
        return False


def unknown_name(name: str) -> UnknownEstimatorError:
    """The error for a name no rule resolves: close matches, the forms, and ``arch:`` for architecture names."""
    plain = [*_baseline_names(), *FIXED, *_shipped_names()]
    pool = list_estimators() if (REFINE_SUFFIX in name or RUNTIME_SEP in name) else plain
    close = difflib.get_close_matches(name, pool, n=4, cutoff=0.6)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    if is_architecture_name(name):
        hint = (f" ({name!r} is an architecture with no shipped weights: write {ARCH_PREFIX}{name} for random "
                "weights, speed only)") + hint
    fixed = ", ".join([*_baseline_names(), *FIXED])
    shipped = ", ".join(_shipped_names()) or "none installed"
    return UnknownEstimatorError(f"unknown estimator {name!r}{hint}; known: {fixed}; shipped networks: {shipped}; "
                         f"or NAME{REFINE_SUFFIX}, NET{RUNTIME_SEP}RUNTIME, {ARCH_PREFIX}ARCHITECTURE, a run folder "
                         "or a .safetensors file")


def prerequisites(name: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(needs, requires)`` of a name without building it: the keyword arguments it must be given
    (``("log",)`` for the oracle) and the optional packages it needs (a runtime's); as its card says."""
    from prgflow.estimators.runtime import runtime_packages

    from prgflow.shipped import GRAPH_RUNTIME, ships_graph

    needs = ("log",) if name == "oracle" else ()
    inner = name[: -len(REFINE_SUFFIX)] if name.endswith(REFINE_SUFFIX) else name
    if CASCADE_SEP in inner:
        body, sep, runtime = inner.rpartition(RUNTIME_SEP)
        members = [f"{m}{sep}{runtime}" for m in _members(inner)] if sep else inner.split(CASCADE_SEP)
        return needs, tuple(dict.fromkeys(r for m in members for r in prerequisites(m)[1]))
    net, sep, runtime = inner.rpartition(RUNTIME_SEP)
    if not sep:
        return needs, (("torch",) if kind_of(inner) == "network" else ())
    if runtime == GRAPH_RUNTIME and ships_graph(net):
        return needs, ("onnxruntime",)
    return needs, runtime_packages(runtime)


def kind_of(name: str) -> str:
    """The kind a listed-form name resolves to, from the name alone (nothing is built)."""
    if name.endswith(REFINE_SUFFIX):
        return "refined"
    if CASCADE_SEP in name:
        return "cascade"
    if RUNTIME_SEP in name:
        return "runtime"
    if name == "oracle":
        return "oracle"
    if name in _baseline_names() or name == "px4flow":
        return "classical"
    return "network"


def list_estimators(pattern: str = "*", kind: str | None = None) -> list[str]:
    """The names shipped with this install that match ``pattern`` (fnmatch) and ``kind`` (one of :data:`KINDS`).

    In this order: the classical baselines (paper table order), ``px4flow``,
    ``oracle``, the shipped networks, every baseline, px4flow and network ``+lk``, then
    every shipped network under every runtime (``NET@RUNTIME``; runtimes whose
    optional package is missing are listed too: their card's ``requires``
    says what they need), then the default cascade :data:`DEFAULT_NETWORK` alone and
    refined.  Paths, ``arch:`` names and other cascades are open-ended and not
    listed.
    """
    if kind is not None and kind not in KINDS:
        raise RegistryError(f"unknown estimator kind {kind!r}; kinds: {', '.join(KINDS)}")
    from prgflow.estimators.runtime import runtime_names

    base, nets = _baseline_names(), _shipped_names()
    names = [*base, *FIXED, *nets, *(n + REFINE_SUFFIX for n in (*base, "px4flow", *nets)),
             *(f"{n}{RUNTIME_SEP}{r}" for n in nets for r in runtime_names()),
             *((DEFAULT_NETWORK, DEFAULT_NETWORK + REFINE_SUFFIX) if all(m in nets for m in _members(DEFAULT_NETWORK)) else ())]
    return [n for n in names if fnmatch.fnmatchcase(n, pattern) and (kind is None or kind_of(n) == kind)]


def _members(cascade: str) -> list[str]:
    """The member networks of a cascade name, without its ``@RUNTIME``."""
    body = cascade.rpartition(RUNTIME_SEP)[0] or cascade
    return body.split(CASCADE_SEP)


def one_pair_estimator(name: str, **options):
    """Any estimator name behind the one-pair :class:`~prgflow.baselines.Baseline` interface
    (``estimate(p1, p2) -> [3]``, a ``BaselineCard``), so deep and classical rows share one table: a classical
    baseline as itself, anything else of :func:`create_estimator` through
    :class:`~prgflow.estimators.classical.PairBaseline`."""
    from prgflow.baselines import BASELINES
    from prgflow.estimators.classical import PairBaseline

    if name in BASELINES:
        return BASELINES.get(name)()
    try:
        return PairBaseline(create_estimator(name, **options))
    except UnknownEstimatorError as err:
        raise UnknownEstimatorError(str(err).replace("unknown estimator", "unknown classical baseline or estimator", 1)) from None
