"""The closed-form IP curve model of every fit (Appendix 4): a body, a controller, the layout of the
estimator that made the data, and the CoM height the IP is divided by.

- :class:`Layout` -- where and how the estimator reads the IP: the band-weighted closed form at the
  analysis band centres (the ``bpf_*`` definitions, e.g. the filter method of eqs. 9-10, ``bpf_pca``), the
  co-spectrum weighted by the Welch window's kernel at the spectral bins (the ``cpsd_*`` ones;
  :func:`dipbalance.core.closed_form.welch_weights`), or the co-spectrum at given frequencies
  (:func:`pointwise_weights`); and the estimator's definition (:mod:`dipbalance.core.definitions`) applied to
  that expected co-spectrum. ``cpsd_gain`` has none here (:data:`~dipbalance.core.bands.NO_CLOSED_FORM`).
- :class:`FitGrid` -- the grid of a fit: beta and sigma_r, and omega for a cross-weighted controller.
- :class:`CurveModel` -- IP / CoM height of one body and controller (:mod:`dipbalance.fit.controller`) on one
  layout. The two noise inputs are uncorrelated, so the band co-spectrum is ``S(sigma_r) = sigma_r^2 A + B``
  (:func:`dipbalance.core.closed_form.noise_components`): one design per (beta, omega) and one frequency
  response per design, every sigma_r then free; :meth:`CurveModel.curves` evaluates a whole grid
  (:class:`GridCurves`), caching each design's components for the points off the grid a refinement visits.
- :class:`ModelSettings` -- what the model takes from the config: ``simulation.fs``, the analysis bands,
  the co-spectral settings and ``controller.Q``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..core.bands import BAND_PASS, CROSS_SPECTRAL, NO_CLOSED_FORM, SpectralSettings, check_definition
from ..core.closed_form import BandWeights, band_weights, cospectrum, noise_components, welch_weights
from ..core.definitions import ip_fit
from ..core.ip import IPSettings
from ..core.model import BodyParams
from .controller import Controller

__all__ = [
    "PARAMS",
    "pointwise_weights",
    "ip_from_noise_components",
    "pointwise_ip",
    "Layout",
    "FitGrid",
    "GridCurves",
    "CurveModel",
    "ModelSettings",
]

#: The parameters of a fit, in the grid's axis order (omega only with a cross-weighted controller).
PARAMS = ("beta", "sigma_r", "omega")


def pointwise_weights(f) -> BandWeights:
    """Weights that make :func:`~dipbalance.core.closed_form.noise_components` evaluate the co-spectrum
    at the frequencies ``f`` themselves (no band integration): the closed form of the co-spectral
    estimator at its bins."""
    f = np.asarray(f, dtype=float)
    return BandWeights(centers=f, f=f, W=np.eye(len(f)))


def ip_from_noise_components(A: np.ndarray, B: np.ndarray, sigma_rs, estimator: str = "bpf_pca") -> np.ndarray:
    """IP height (m) per sigma_r and frequency from ``S = sigma_r^2 A + B``
    (:func:`~dipbalance.core.closed_form.cospectrum`) by the definition ``estimator``
    (:func:`dipbalance.core.definitions.ip_fit`): ``*_pca`` the principal axis (eq. 10), ``*_geom`` the
    regression ``S_theta,CoP / S_theta,theta``, ``cpsd_sdratio`` ``sqrt(S_CoP,CoP / S_theta,theta)``.

    Returns
    -------
    ndarray, shape (n_sigma, n_f)
    """
    return ip_fit(_with_closed_form(estimator), cospectrum(A, B, sigma_rs)).ip


def _with_closed_form(estimator: str) -> str:
    check_definition(estimator, "estimator")
    if estimator in NO_CLOSED_FORM:
        raise ValueError(f"estimator {estimator!r} has no closed form in this model: {NO_CLOSED_FORM[estimator]}")
    return estimator


def pointwise_ip(body: BodyParams, K, f, sigma_r: float, estimator: str = "bpf_pca") -> np.ndarray:
    """Closed-form IP height (m) at the frequencies ``f`` (the co-spectrum at ``f`` itself, no band or window
    weighting) by the definition ``estimator``."""
    return Layout.pointwise(f, estimator).ip(body, K, sigma_r)


@dataclass(frozen=True, eq=False)
class Layout:
    """The estimator's layout: the frequency weights of its closed form and its definition (one of the six of
    :mod:`dipbalance.core.definitions` with a closed form in this model; ValueError naming the reason for
    ``cpsd_gain``)."""

    weights: BandWeights
    estimator: str

    def __post_init__(self):
        _with_closed_form(self.estimator)

    @property
    def f(self) -> np.ndarray:
        return self.weights.centers

    def ip(self, body: BodyParams, K, sigma_r: float) -> np.ndarray:
        """IP height (m) at the layout's frequencies of the loop ``u = -K x`` with noise ratio ``sigma_r``."""
        return ip_from_noise_components(*noise_components(body, K, self.weights), [sigma_r], self.estimator)[0]

    @classmethod
    def band_weighted(cls, fs: float, bands: IPSettings, estimator: str = "bpf_pca") -> Layout:
        """A band-pass definition: band-weighted at the band centres of ``bands`` for records at ``fs`` Hz
        (default ``bpf_pca``, the filter method of eqs. 9-10)."""
        return cls(band_weights(fs, bands), check_definition(estimator, "estimator", BAND_PASS))

    @classmethod
    def welch_kernel(cls, ss: SpectralSettings, estimator: str = "cpsd_pca") -> Layout:
        """A cross-spectral definition: at the bins of ``ss``, weighted by its Welch window's kernel."""
        weights = welch_weights(ss.bins(), ss.fs, ss.segment()[0])
        return cls(weights, check_definition(estimator, "estimator", CROSS_SPECTRAL))

    @classmethod
    def pointwise(cls, f, estimator: str) -> Layout:
        """The co-spectrum at the frequencies ``f`` themselves."""
        return cls(pointwise_weights(f), estimator)

    @classmethod
    def for_estimator(cls, estimator: str, fs: float, bands: IPSettings, spectral: SpectralSettings | None) -> Layout:
        """The closed form of the data ``estimator`` made: :meth:`band_weighted` for a ``bpf_*`` definition
        (``bands`` at ``fs`` Hz), :meth:`welch_kernel` for a ``cpsd_*`` one (``spectral``)."""
        if check_definition(estimator, "estimator") in BAND_PASS:
            return cls.band_weighted(fs, bands, estimator)
        return cls.welch_kernel(spectral, estimator)


@dataclass(frozen=True)
class FitGrid:
    """The grid of a fit, each axis in increasing order: beta and sigma_r, and omega (None: the paper's
    ``R = alpha diag(beta, 1/beta)``, no omega axis)."""

    beta: tuple
    sigma_r: tuple
    omega: tuple | None = None

    def __post_init__(self):
        for name in self.params:
            object.__setattr__(self, name, tuple(float(v) for v in np.atleast_1d(getattr(self, name))))

    @property
    def params(self) -> tuple[str, ...]:
        return PARAMS if self.omega is not None else PARAMS[:2]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(getattr(self, n)) for n in self.params)

    @property
    def omegas(self) -> tuple:
        """The omega values of the designs: the grid's, or (0,)."""
        return self.omega if self.omega is not None else (0.0,)

    def values(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float)

    def point(self, index) -> dict:
        """The parameter values of the cell ``index`` (a tuple of indices in :attr:`params` order)."""
        return {n: getattr(self, n)[int(k)] for n, k in zip(self.params, index)}


@dataclass(frozen=True, eq=False)
class GridCurves:
    """The closed-form IP ratio of every cell of a grid.

    Attributes
    ----------
    grid : FitGrid
    f : ndarray, shape (n_f,)
    ratio : ndarray, shape ``grid.shape + (n_f,)``
        IP / CoM height; NaN in the cells of a design without a gain.
    reason : ndarray of str, shape (n_beta,) or (n_beta, n_omega)
        Why a design has no gain ("" where it has).
    """

    grid: FitGrid
    f: np.ndarray
    ratio: np.ndarray
    reason: np.ndarray


class CurveModel:
    """Closed-form IP / CoM height of one body and controller on one estimator layout.

    Parameters
    ----------
    body : BodyParams
    controller : Controller
        E.g. :class:`~dipbalance.fit.controller.LQR` (alpha, Q).
    layout : Layout
    height : float, optional
        CoM height the IP is divided by (default ``body.com_height_upright``).
    strict : bool
        A design without a gain raises (the body-model and group fits, whose grids must be stable
        everywhere); otherwise its curve is NaN (the delay refit, where a delay destabilises some betas;
        the cross-weighted grid, whose omega range reaches a non-definite ``R``).
    """

    def __init__(self, body: BodyParams, controller: Controller, layout: Layout, height=None, strict: bool = True):
        self.body, self.controller, self.layout, self.strict = body, controller, layout, strict
        self.height = float(body.com_height_upright if height is None else height)
        self._cache: dict = {}
        self._grids: dict = {}

    @property
    def f(self) -> np.ndarray:
        return self.layout.f

    @property
    def alpha(self) -> float:
        return self.controller.alpha

    def _store(self, key: tuple, K, reason: str):
        if reason:
            if self.strict:
                raise ValueError(
                    f"{self.body.name}: {reason} at alpha={self.alpha:g}, beta={key[0]:g}, omega={key[1]:g}"
                )
            self._cache[key] = None
        else:
            self._cache[key] = self.controller.components(self.body, K, self.layout.weights, key)

    def components(self, beta: float, omega: float = 0.0):
        """``(A, B)`` of the design (cached), or None if it has no gain (see ``strict``)."""
        key = (float(beta), float(omega))
        if key not in self._cache:
            K, reason = self.controller.gains(self.body, [key[0]], [key[1]])
            self._store(key, K[0], reason[0])
        return self._cache[key]

    def ratio(self, beta: float, sigma_rs, omega: float = 0.0) -> np.ndarray:
        """IP / CoM height, shape ``(n_sigma, n_f)``; NaN for a design without a gain."""
        c = self.components(beta, omega)
        if c is None:
            return np.full((np.size(sigma_rs), len(self.f)), np.nan)
        return ip_from_noise_components(*c, sigma_rs, self.layout.estimator) / self.height

    def curves(self, grid: FitGrid) -> GridCurves:
        """IP / CoM height of every cell of ``grid`` (cached per grid): the gains of all its designs at once
        (:meth:`Controller.gains`), then each design's components."""
        if grid not in self._grids:
            bb, oo = (v.ravel() for v in np.meshgrid(grid.values("beta"), grid.omegas, indexing="ij"))
            K, reason = self.controller.gains(self.body, bb, oo)
            for b, o, k, r in zip(bb, oo, K, reason):
                if (float(b), float(o)) not in self._cache:
                    self._store((float(b), float(o)), k, r)
            ratio = np.stack([self.ratio(b, grid.sigma_r, o) for b, o in zip(bb, oo)])
            shape = (len(grid.beta), len(grid.omegas), len(grid.sigma_r), len(self.f))
            ratio = np.moveaxis(ratio.reshape(shape), 1, 2).reshape(grid.shape + (len(self.f),))
            why = np.asarray(reason, dtype=str).reshape(shape[:2])
            self._grids[grid] = GridCurves(grid, self.f, ratio, why if grid.omega is not None else why[:, 0])
        return self._grids[grid]

    def grid(self, betas, sigma_rs) -> np.ndarray:
        """IP / CoM height over a (beta, sigma_r) grid, shape ``(n_beta, n_sigma, n_f)``."""
        return self.curves(FitGrid(betas, sigma_rs)).ratio

    def with_body(self, body: BodyParams) -> CurveModel:
        """The same controller and layout for another body (its own upright CoM height)."""
        return CurveModel(body, self.controller, self.layout, None, self.strict)


@dataclass(frozen=True)
class ModelSettings:
    """What the closed-form model of a fit takes from the config: the sampling rate of the analysed
    signals (``simulation.fs``), the analysis bands (``analysis``), the co-spectral settings
    (``analysis.spectral``; None for a stage that reads no co-spectral key) and the LQR state weight
    (``controller.Q``)."""

    fs: float
    bands: IPSettings
    spectral: SpectralSettings | None
    Q: tuple | None

    @classmethod
    def from_config(cls, simulation: Mapping, analysis: Mapping, controller: Mapping) -> ModelSettings:
        spectral = SpectralSettings.from_config(analysis["spectral"]) if "spectral" in analysis else None
        Q = controller["Q"]
        return cls(float(simulation["fs"]), IPSettings.from_config(analysis), spectral, None if Q is None else tuple(Q))
