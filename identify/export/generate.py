"""The exported controller's C: the constants of one calibrated controller poured into a fixed C body.

The controller is the one ``identify validate`` replays for a rig file: the gains of its
``[controller]`` and, as the controller's model, the bundle given or the file's ``model_bundle``.
Its numbers come from the record the workbench's compiled controller reads
(:meth:`CascadeController.kernel_params`) and from the valve map's kernel arrays, printed as
shortest round-trip decimals, so the C constants are the same doubles. The C itself is in
``templates/``: a header, a body that is the same for every export, and one valve-flow fragment
per valve family (Perondi-Guenther, ISO 6358).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template
from types import MappingProxyType
from typing import Any, NamedTuple

from servopneu.controller import CascadeController
from servopneu.plant import Bundle
from servopneu.plant.bundle import software_version
from servopneu.plant.errors import MissingSectionError
from servopneu.plant.files import atomic_write_text, sha256_file
from servopneu.plant.parameters import check_number
from servopneu.plant.rig import RHO0, T0
from servopneu.plant.valve import ValveKernel
from servopneu.plant.valve_flow import ISO6358, LAMINAR_RATIO, PERONDI_GUENTHER

from ..logs.reader import as_rig_file
from ..logs.rigfile import RigFile
from .errors import ExportError

#: the files an export writes into its folder
HEADER, SOURCE, README = "servopneu_controller.h", "servopneu_controller.c", "README.md"
#: the control period [s] an export is made for unless told otherwise: the workbench's 1 kHz
DEFAULT_PERIOD = 1e-3
#: doubles in the C state (v_hat, z_hat, y_prev, acc, started)
STATE_DOUBLES = 5


class ValveFamily(NamedTuple):
    """How one valve model's flow is written in C: its kernel kind, fragment, and constants."""

    kind: int
    template: str
    constants: Callable[[ValveKernel], dict[str, str]]


@dataclass(frozen=True)
class SourceFile:
    """A file the export came from.

    Attributes
    ----------
    role : str
        ``"bundle"``, ``"rig file"`` or ``"controller model"`` (the rig file's ``model_bundle``).
    path : str or None
        As given (None for an object passed from Python).
    sha256 : str or None
        Hex digest of the file's bytes (None without a file).
    """

    role: str
    path: str | None
    sha256: str | None

    def line(self) -> str:
        """``role: path, sha256 <hex>``, or ``role: a Python object (no file)``."""
        if self.path is None:
            return f"{self.role}: a Python object (no file)"
        return f"{self.role}: {self.path}, sha256 {self.sha256}"


@dataclass(frozen=True)
class Export:
    """An exported controller.

    Attributes
    ----------
    directory : pathlib.Path
        The folder written.
    files : tuple of pathlib.Path
        The header, the C file and the README.
    controller : CascadeController
        The workbench's controller it is (the one ``identify validate`` replays).
    period : float
        ``SERVOPNEU_PERIOD_S`` [s].
    raw_scale, raw_offset : float
        The rig file's ``[signals.u]`` scale [V per raw unit] and offset [V].
    sources : tuple of SourceFile
        Bundle, rig file and (with ``model_bundle``) the controller's model.
    rig : RigFile
        The rig file (it maps the signals of the rig's logs for a check).
    """

    directory: Path
    files: tuple[Path, ...]
    controller: CascadeController
    period: float
    raw_scale: float
    raw_offset: float
    sources: tuple[SourceFile, ...]
    rig: RigFile

    @property
    def source_path(self) -> Path:
        """The C file."""
        return self.directory / SOURCE


def c_double(value: float, name: str) -> str:
    """A C double literal that reads back as ``value`` exactly (Python's shortest round-trip repr).

    Raises
    ------
    ExportError
        ``value`` is not finite (names it).
    """
    x = float(value)
    if not math.isfinite(x):
        raise ExportError(f"{name}: expected a finite number to export, found {x!r}")
    return repr(x)


def c_list(values: Iterable[float], name: str) -> str:
    """Comma-separated C double literals (:func:`c_double`)."""
    return ", ".join(c_double(v, f"{name}[{i}]") for i, v in enumerate(values))


def _perondi_constants(k: ValveKernel) -> dict[str, str]:
    return {"p_atm": c_double(k.cond[1], "valve atmospheric pressure"),
            "inv_span": c_double(k.cond[3], "valve 1/(ps - p_atm)"),
            "n_coef": str(k.coef.shape[1]),
            **{f"coef_{i}": c_list(k.coef[i], f"valve.pressure_branches[{i}]") for i in range(4)}}


def _iso_constants(k: ValveKernel) -> dict[str, str]:
    # C rho0 and sqrt(T0/T) as the compiled model forms them: (C * RHO0) * p_up * sqrt(T0 / T) * psi
    return {"p_atm": c_double(k.cond[1], "valve atmospheric pressure"),
            "p_supply": c_double(k.cond[0], "valve supply pressure"),
            "sqrt_t0_t": c_double(math.sqrt(T0 / k.cond[2]), "sqrt(T0 / supply temperature)"),
            "laminar_ratio": c_double(LAMINAR_RATIO, "laminar ratio"),
            "c_rho0": c_list((k.coef[i, 0] * RHO0 for i in range(4)), "valve C rho0"),
            "b": c_list(k.coef[:, 1], "valve.paths b"),
            "m": c_list(k.coef[:, 2], "valve.paths m")}


#: valve model name (the bundle's ``valve.model``) -> how its flow is exported
FAMILIES: Mapping[str, ValveFamily] = MappingProxyType({
    "perondi-guenther": ValveFamily(PERONDI_GUENTHER, "valve_perondi_guenther.c.in", _perondi_constants),
    "iso6358": ValveFamily(ISO6358, "valve_iso6358.c.in", _iso_constants),
})


def _template(name: str) -> Template:
    return Template(resources.files(__package__).joinpath("templates", name).read_text(encoding="utf-8"))


def _file_source(role: str, path: str | os.PathLike[str]) -> SourceFile:
    return SourceFile(role, str(path), sha256_file(path))


def _load_bundle(bundle: Bundle | str | os.PathLike[str]) -> tuple[Bundle, SourceFile]:
    if isinstance(bundle, Bundle):
        return bundle, SourceFile("bundle", None, None)
    if isinstance(bundle, (str, os.PathLike)):
        return Bundle.load(bundle), _file_source("bundle", bundle)
    raise ExportError(f"bundle: expected a Bundle or the path of a bundle file, found {type(bundle).__name__}")


def _require(model: Bundle, source: SourceFile, section: str, purpose: str) -> None:
    try:
        model.require(section, purpose)
    except MissingSectionError as exc:
        where = source.path if source.path is not None else source.role
        raise MissingSectionError(f"{where}: {exc}") from None


def resolve_controller(bundle: Bundle | str | os.PathLike[str], rig: RigFile | str | os.PathLike[str]
                       ) -> tuple[CascadeController, RigFile, tuple[SourceFile, ...]]:
    """The controller ``identify validate`` replays for ``rig``: its ``[controller]`` gains on the
    model ``bundle`` (or the file's ``model_bundle``, relative to the rig file).

    Parameters
    ----------
    bundle : Bundle or path
        The calibrated bundle.
    rig : RigFile or path
        The rig file; needs ``[controller]``.

    Returns
    -------
    (CascadeController, RigFile, tuple of SourceFile)

    Raises
    ------
    ExportError
        No rig file, a rig file without ``[controller]``, a valve model the export cannot invert.
    MissingSectionError
        The controller's model has no valve or friction section (names the file and the command).
    BundleError, RigFileError, ParameterError (InputError)
        A file that cannot be read, bad gains (K >= 2/sigma1, eq. 46).
    """
    model, bundle_source = _load_bundle(bundle)
    if rig is None:
        raise ExportError("--rig: expected the rig file whose [controller] runs on the rig, found none")
    rigfile = as_rig_file(rig)
    sources = [bundle_source]
    name = f"rig file {rigfile.path}" if rigfile.path is not None else "rig file"
    if rigfile.path is not None:
        sources.append(_file_source("rig file", rigfile.path))
    if rigfile.controller is None:
        raise ExportError(f"{name}: no [controller] table: the export needs the gains that run on the rig "
                          f"(KD, lambda, Kp, K, kv, velocity_filter_tau, friction_compensation, ...)")
    settings = rigfile.controller
    model_source = bundle_source
    if settings.model_bundle is not None:
        base = rigfile.path.parent if rigfile.path is not None else Path(".")
        model_path = base / settings.model_bundle
        model, model_source = Bundle.load(model_path), _file_source("controller model", model_path)
        sources.append(model_source)
    _require(model, model_source, "valve", "export the controller (valve inverse, eq. 38)")
    _require(model, model_source, "friction", "export the controller (friction observer, eqs 21-23)"
             if settings.friction_compensation else "export the controller as identify validate replays it")
    valve_model = getattr(model.valve, "model", type(model.valve).__name__)
    family = FAMILIES.get(valve_model)
    if family is None or model.valve.kernel.kind != family.kind:
        where = model_source.path if model_source.path is not None else "bundle"
        raise ExportError(f"{where}: valve.model: expected a valve model with an exported inverse "
                          f"({', '.join(FAMILIES)}), found {valve_model!r}")
    return CascadeController.from_settings(model, settings), rigfile, tuple(sources)


def _raw_command(rigfile: RigFile) -> tuple[float, float]:
    spec = rigfile.signals.get("u")
    return (1.0, 0.0) if spec is None else (spec.scale, spec.offset)


def render(controller: CascadeController, period: float, raw_scale: float, raw_offset: float,
           sources: Iterable[SourceFile]) -> dict[str, str]:
    """The header, the C file and the README of an export.

    Parameters
    ----------
    controller : CascadeController
        The controller (gains and model; its valve one of :data:`FAMILIES`).
    period : float
        Control period [s].
    raw_scale, raw_offset : float
        SI command = raw * scale + offset [V].
    sources : iterable of SourceFile
        Where it came from (written into the comments and the README).

    Returns
    -------
    dict
        File name -> text.

    Raises
    ------
    ExportError
        A valve model without an exported inverse, or a non-finite number.
    """
    valve = controller.bundle.valve
    family = FAMILIES.get(getattr(valve, "model", None))
    if family is None or valve.kernel.kind != family.kind:
        raise ExportError(f"valve.model: expected a valve model with an exported inverse ({', '.join(FAMILIES)}), "
                          f"found {getattr(valve, 'model', type(valve).__name__)!r}")
    sources = tuple(sources)
    record = controller.kernel_params()[0]
    k = valve.kernel
    software = software_version()
    source_lines = "\n * ".join(s.line().replace("*/", "* /") for s in sources)
    values: dict[str, Any] = {name: c_double(record[name], f"controller.{name}") for name in record.dtype.names
                              if name != "friction_compensation"}
    values.update({
        "software": software, "source_lines": source_lines, "period": c_double(period, "--period"),
        "state_doubles": str(STATE_DOUBLES), "friction_compensation": "1" if record["friction_compensation"] else "0",
        "two_over_pi": c_double(2.0 / math.pi, "2/pi"), "valve_model": valve.model, "n_knots": str(k.knots.size),
        "knots": c_list(k.knots, "valve.opening.u"), "opening_1": c_list(k.opening[0], "valve.opening.chamber_1"),
        "opening_2": c_list(k.opening[1], "valve.opening.chamber_2"), "u_min": c_double(k.u_min, "valve u_min"),
        "u_max": c_double(k.u_max, "valve u_max"), "raw_scale": c_double(raw_scale, "[signals.u] scale"),
        "raw_offset": c_double(raw_offset, "[signals.u] offset"),
    })
    values["valve_flow"] = _template(family.template).substitute(family.constants(k))
    settings = controller.settings()
    readme = _template("README.md.in").substitute(
        software=software, period=repr(float(period)), rate=f"{1.0 / period:g}",
        sources="\n".join(f"- {s.line()}" for s in sources), valve_model=valve.model,
        settings="\n".join(f"| `{key}` | {value!r} |" for key, value in settings.items()),
        u_min=repr(float(k.u_min)), u_max=repr(float(k.u_max)), raw_scale=repr(float(raw_scale)),
        raw_offset=repr(float(raw_offset)), state_doubles=str(STATE_DOUBLES))
    return {HEADER: _template("servopneu_controller.h.in").substitute(values),
            SOURCE: _template("servopneu_controller.c.in").substitute(values), README: readme}


def export_controller(bundle: Bundle | str | os.PathLike[str], rig: RigFile | str | os.PathLike[str],
                      out: str | os.PathLike[str], *, period: float = DEFAULT_PERIOD) -> Export:
    """Write the controller ``identify validate`` replays for ``rig`` as C99 into ``out``.

    Parameters
    ----------
    bundle : Bundle or path
        The calibrated bundle (the controller's model unless the rig file names a ``model_bundle``).
    rig : RigFile or path
        The rig file: its ``[controller]`` (required) and ``[signals.u]`` scale and offset.
    out : path
        The folder for ``servopneu_controller.h``, ``servopneu_controller.c`` and ``README.md``
        (created; these three files are replaced, each atomically, other files are left alone).
    period : float
        The control period [s] the controller runs at (``SERVOPNEU_PERIOD_S``), > 0.

    Returns
    -------
    Export

    Raises
    ------
    ExportError, MissingSectionError, BundleError, RigFileError, ParameterError (InputError)
        As :func:`resolve_controller`; a period that is not a positive number.
    """
    period = check_number("--period", period, "s", lower=0.0, lower_open=True, error=ExportError)
    controller, rigfile, sources = resolve_controller(bundle, rig)
    scale, offset = _raw_command(rigfile)
    texts = render(controller, period, scale, offset, sources)
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    files = tuple(atomic_write_text(directory / name, texts[name]) for name in (HEADER, SOURCE, README))
    return Export(directory, files, controller, period, scale, offset, sources, rigfile)
