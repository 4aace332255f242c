"""Registries of robots, controllers and scenarios: one entry (name, label, builder, description) each.

The CLI's choices and help texts, the errors' lists of names and the reports' labels are generated
from these entries, and every per-kind fact of a controller lives either on its registry entry
(:class:`ControllerEntry`: the default-gain rule for any arm, the NumPy twin, whether ``linearize``
offers it, its role in the paper's comparison) or on the :class:`~symbolic.control.controller.Controller`
its builder returns (the meaning and unit of each parameter, which the C header prints; the
nominal-model feed-forward of its torque).  Lists such as "the kinds with a NumPy twin" are live
queries of a registry (:meth:`Registry.view`), so they also see entries registered later.

Adding a controller kind therefore touches no module of the package: a symbolic builder (a
function that returns a Controller, its parameters declared with their meanings and units by
:class:`~symbolic.control.controller.ParamBuilder`), then one
``fnnsmc_cg.presets.CONTROLLERS.register(name, label, builder, description, for_robot=...)``
(or ``with CONTROLLERS.registered(...):`` for a temporary one, as ``tests/test_controller_extension.py``
does); see "Adding a controller" in ``docs/development.md``.
"""
from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Callable, Iterator

from symbolic.errors import ConfigError, check_choice

__all__ = ["Entry", "ControllerEntry", "ROLES", "Names", "Registry"]


@dataclass(frozen=True)
class Entry:
    """One registered item.

    Attributes
    ----------
    name : str
        The name used on the command line and in files (``"fnnsmc"``).
    label : str
        The name shown in reports and figures (``"FNN-SMC"``).
    builder : callable
        Builds the item (a RobotModel, Controller or Scenario).
    description : str
        One line for help texts.
    public : bool
        Listed in the CLI's choices and help (False: reachable by name, e.g. a variant for the report).
    for_robot : callable, optional
        ``for_robot(model, Ts) -> item``: builds the item for any robot model (controllers with
        default gains from the model, :mod:`fnnsmc_cg.tuning`); None where there is no such rule.
    """

    name: str
    label: str
    builder: Callable
    description: str
    public: bool = True
    for_robot: Callable | None = None


#: The roles of a controller in the paper's comparison (:attr:`ControllerEntry.role`): the
#: controller the paper proposes, what it is compared with, and the ablation (the proposed one
#: with a part switched off).
ROLES = ("proposed", "baseline", "ablation")


@dataclass(frozen=True)
class ControllerEntry(Entry):
    """A registered controller: the :class:`Entry` fields and the facts of its kind.

    Attributes
    ----------
    name, label, builder, description, public, for_robot
        As :class:`Entry`; ``builder(Ts=..., name=..., **options) -> Controller`` is the preset
        (on the paper arm), ``for_robot(model, Ts, **options) -> Controller`` the default gains
        for any arm (None: ``--robot`` refuses the controller).
    kind : str
        The ``Controller.kind`` the builders return (default: ``name``; a variant of another kind
        names that kind, e.g. ``"fnnsmc"`` for ``fnnsmc_printed``).
    numpy : callable, optional
        ``numpy(controller) -> twin``: the NumPy reference of controllers of this kind
        (:func:`fnnsmc_cg.presets.numpy_controller` looks it up by ``Controller.kind``);
        None: the ``numpy`` backend refuses the kind.
    linearize : bool
        ``fnnsmc-cg linearize --controller`` offers it (its linearised loop is meaningful:
        ``fnnsmc_cg.linearize`` takes any Controller, this is the choice of the CLI and its help).
    role : str, optional
        Its role in the paper's comparison (one of :data:`ROLES`; :mod:`fnnsmc_cg.report.claims`),
        None: not part of it.
    """

    kind: str | None = None
    numpy: Callable | None = None
    linearize: bool = False
    role: str | None = None

    def __post_init__(self):
        if self.kind is None:
            object.__setattr__(self, "kind", self.name)
        if not isinstance(self.kind, str) or not self.kind:
            raise ConfigError(f"kind: expected the Controller.kind the builder returns (a non-empty str), "
                              f"got {self.kind!r}")
        if self.numpy is not None and not callable(self.numpy):
            raise ConfigError(f"numpy: expected a callable numpy(controller) -> twin or None, got {self.numpy!r}")
        if not isinstance(self.linearize, bool):
            raise ConfigError(f"linearize: expected True or False, got {self.linearize!r}")
        if self.role is not None:
            check_choice("role", self.role, ROLES, ConfigError)


class Names(Sequence):
    """A read-only tuple of names that is a live query: evaluated at every use.

    Iterating, indexing, ``in``, ``len``, comparing with a tuple and ``+`` behave as on the tuple
    the query returns at that moment, so a module constant made of it (``presets.LINEARIZED``)
    also lists entries registered after import (and drops unregistered ones).

    Parameters
    ----------
    query : callable
        ``query() -> tuple of str``.
    what : str
        What the names are, for ``repr``.
    """

    def __init__(self, query: Callable[[], tuple], what: str = "names"):
        self._query = query
        self._what = what

    def _names(self) -> tuple:
        return tuple(self._query())

    def __getitem__(self, i):
        return self._names()[i]

    def __len__(self) -> int:
        return len(self._names())

    def __iter__(self):
        return iter(self._names())

    def __contains__(self, name) -> bool:
        return name in self._names()

    def __eq__(self, other) -> bool:
        if isinstance(other, Names):
            other = other._names()
        return self._names() == tuple(other) if isinstance(other, (tuple, list)) else NotImplemented

    __hash__ = None  # a live view is not a constant key

    def __add__(self, other) -> tuple:
        return self._names() + tuple(other)

    def __radd__(self, other) -> tuple:
        return tuple(other) + self._names()

    def __repr__(self) -> str:
        return f"Names({self._what}: {self._names()!r})"


class Registry:
    """An ordered set of :class:`Entry` keyed by name.

    Parameters
    ----------
    kind : str
        What the entries are (``"controller"``), used as the argument name in error messages.
    exc : type
        Exception raised for an unknown name (default :class:`ConfigError`).
    entry_type : type
        The entries' class (default :class:`Entry`; :class:`ControllerEntry` for controllers): its
        fields beyond Entry's are the keyword ``facts`` of :meth:`register`.
    """

    def __init__(self, kind: str, exc: type[Exception] = ConfigError, entry_type: type = Entry):
        if not (isinstance(entry_type, type) and issubclass(entry_type, Entry)):
            raise ConfigError(f"entry_type: expected Entry or a subclass of it, got {entry_type!r}")
        self.kind = kind
        self.exc = exc
        self.entry_type = entry_type
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, label: str, builder: Callable, description: str, *, public: bool = True,
                 for_robot: Callable | None = None, **facts) -> Entry:
        """Add an entry.

        Parameters
        ----------
        name, label, builder, description, public, for_robot
            See :class:`Entry`.
        **facts
            The further fields of the registry's ``entry_type`` (for controllers ``kind``,
            ``numpy``, ``linearize``, ``role``: :class:`ControllerEntry`).

        Returns
        -------
        Entry
            Of the registry's ``entry_type``.

        Raises
        ------
        ConfigError
            The name is taken, is not a non-empty str, or a fact is unknown or invalid.
        """
        if not isinstance(name, str) or not name:
            raise ConfigError(f"name: expected a non-empty str for the {self.kind}, got {name!r}")
        if name in self._entries:
            raise ConfigError(f"{self.kind}: the name {name!r} is already registered")
        known = [f.name for f in dataclasses.fields(self.entry_type)][len(dataclasses.fields(Entry)):]
        unknown = sorted(set(facts) - set(known))
        if unknown:
            raise ConfigError(f"{self.kind}: unknown field{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
                              f"for {name!r}; expected {', '.join(known) if known else 'none'}")
        entry = self.entry_type(name, label, builder, description, public, for_robot, **facts)
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> Entry:
        """Remove the entry ``name`` (the inverse of :meth:`register`).

        Parameters
        ----------
        name : str
            A registered name.

        Returns
        -------
        Entry
            The removed entry.

        Raises
        ------
        ConfigError or the registry's ``exc``
            Unknown name (the message lists the known ones).
        """
        entry = self.get(name)
        del self._entries[name]
        return entry

    @contextlib.contextmanager
    def registered(self, name: str, label: str, builder: Callable, description: str, **kwargs):
        """``with registry.registered(name, ...) as entry:``: an entry for the ``with`` block only.

        Parameters
        ----------
        name, label, builder, description, **kwargs
            As :meth:`register`.

        Yields
        ------
        Entry
            The new entry; it is unregistered when the block ends, also on an exception (unless the
            block already unregistered or replaced it).
        """
        entry = self.register(name, label, builder, description, **kwargs)
        try:
            yield entry
        finally:
            if self._entries.get(name) is entry:
                del self._entries[name]

    def get(self, name: str) -> Entry:
        """The entry of ``name``.

        Parameters
        ----------
        name : str
            A registered name (public or not).

        Returns
        -------
        Entry
            Its entry.

        Raises
        ------
        ConfigError or the registry's ``exc``
            Unknown name (the message lists the known ones).
        """
        check_choice(self.kind, name, tuple(self._entries), self.exc)
        return self._entries[name]

    def build(self, name: str, /, *args, **kwargs):
        """``get(name).builder(*args, **kwargs)``.

        Parameters
        ----------
        name : str
            A registered name.
        *args, **kwargs
            Passed to the entry's builder.

        Returns
        -------
        object
            What the builder returns (a Controller, a RobotModel, ...).
        """
        return self.get(name).builder(*args, **kwargs)

    def names(self, public_only: bool = True) -> tuple:
        """Registered names in registration order.

        Parameters
        ----------
        public_only : bool
            Only the public ones (default); False adds the hidden entries.

        Returns
        -------
        tuple of str
            The names.
        """
        return tuple(e.name for e in self._entries.values() if e.public or not public_only)

    def select(self, where: Callable | None = None, *, public_only: bool = True, attr: str = "name") -> tuple:
        """The entries that satisfy ``where``, as the values of one of their fields.

        Parameters
        ----------
        where : callable, optional
            ``where(entry) -> bool`` (None: every entry).
        public_only : bool
            Only the public entries (default).
        attr : str
            The field returned (``"name"``; ``"kind"`` for the controller kinds), each value once,
            in registration order.

        Returns
        -------
        tuple
            The ``attr`` values of the matching entries, each once, in registration order.
        """
        out = []
        for e in self._entries.values():
            if (e.public or not public_only) and (where is None or where(e)):
                v = getattr(e, attr)
                if v not in out:
                    out.append(v)
        return tuple(out)

    def view(self, where: Callable | None = None, *, public_only: bool = True, attr: str = "name") -> Names:
        """:meth:`select` as a live :class:`Names` (evaluated at every use).

        Parameters
        ----------
        where, public_only, attr
            As :meth:`select`.

        Returns
        -------
        Names
            A live tuple-like view: it runs :meth:`select` again at every use.
        """
        return Names(lambda: self.select(where, public_only=public_only, attr=attr), f"{self.kind} {attr}s")

    def find(self, where: Callable) -> Entry | None:
        """The first entry (public or not, in registration order) with ``where(entry)`` true, or None.

        Parameters
        ----------
        where : callable
            ``where(entry) -> bool``.

        Returns
        -------
        Entry or None
            The first match, None when no entry matches.
        """
        return next((e for e in self._entries.values() if where(e)), None)

    def label(self, name: str) -> str:
        """The report label of ``name``.

        Parameters
        ----------
        name : str
            A registered name.

        Returns
        -------
        str
            Its ``label`` (``"FNN-SMC"`` for ``"fnnsmc"``).
        """
        return self.get(name).label

    def labels(self) -> dict:
        """``{name: label}`` of every entry."""
        return {e.name: e.label for e in self._entries.values()}

    def help(self, names=None) -> str:
        """A help text: ``"pid (PID of Sec. IV.A), af (...)"``.

        Parameters
        ----------
        names : sequence of str, optional
            The names to list (default: the public ones).

        Returns
        -------
        str
            Each name with its description, comma separated.
        """
        names = self.names() if names is None else names
        return ", ".join(f"{n} ({self._entries[n].description})" for n in names)

    def __contains__(self, name) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[Entry]:
        return iter(tuple(self._entries.values()))

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._entries)})"
