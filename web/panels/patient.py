"""The patient shown: the clinician's patients to choose from, and the form that adds one.

Which patient a sign-in showed last is kept (``sessions.signins``): a tab reopened, or
reconnected after a server restart, shows that patient again.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from exogait.models.patient import HEIGHT_RANGE_M, MASS_RANGE_KG, Patient
from exogait.sessions import SessionsError, signins
from exogait.sessions import patients as patient_store
from exogait.sessions.tables import Patient as PatientRow
from exogait.web.panels.controls import typed_number
from exogait.web.panels.tab import Tab

DEMO_PATIENT = "demo patient (75 kg, 1.75 m)"


def patient_label(p: PatientRow) -> str:
    return f"{p.code} (#{p.id}, {p.mass_kg:g} kg, {p.height_m:g} m)"


def first_shown(rows: Sequence[PatientRow], shown_id: int | None) -> PatientRow | None:
    """The patient a tab opens on: the one its sign-in showed last, else the first."""
    shown = [p for p in rows if p.id == shown_id]
    return (shown or list(rows) or [None])[0]


def body_of(row: PatientRow | None) -> Patient:
    """The patient's body, or the demo body for none."""
    return row.body() if row is not None else Patient()


class PatientChooser:
    """The Patient dropdown and "Refresh patient list". ``rows`` and ``shown_id`` are the
    clinician's patients and the patient the sign-in showed last, read by the caller (who
    builds the 3-D body before any control); ``on_chosen`` runs, holding the tab's
    ``patient_change`` lock, after another patient is chosen and the choice is kept."""

    def __init__(
        self,
        tab: Tab,
        rows: Sequence[PatientRow],
        shown_id: int | None,
        on_chosen: Callable[[], None],
    ) -> None:
        self._tab, self._on_chosen = tab, on_chosen
        self._rows, self._shown_id = list(rows), shown_id
        gui = tab.client.gui
        names = self._names()
        first = first_shown(self._rows, shown_id)
        self.patient = gui.add_dropdown(
            "Patient",
            tuple(names),
            initial_value=names[0] if first is None else patient_label(first),
        )
        self.refresh_button = gui.add_button("Refresh patient list")
        self.patient.on_update(tab.act(self._chosen))
        self.refresh_button.on_click(tab.act(self.refresh))

    def _names(self) -> list[str]:
        """The dropdown's entries: the clinician's patients, or the demo body if none."""
        return [patient_label(p) for p in self._rows] or [DEMO_PATIENT]

    def row(self) -> PatientRow | None:
        """The patient the dropdown shows (None: the demo body)."""
        names = [patient_label(p) for p in self._rows]
        if self.patient.value in names:
            return self._rows[names.index(self.patient.value)]
        return first_shown(self._rows, self._shown_id)

    def body(self) -> Patient:
        return body_of(self.row())

    def who(self) -> str:
        """The patient shown, as a line of the page names it."""
        row = self.row()
        return row.code if row is not None else "demo patient"

    def refresh(self, select_id: int | None = None) -> None:
        """Re-read the clinician's patients (added or renamed since the tab opened); keep the
        one shown, or show ``select_id``."""
        with self._tab.patient_change:
            current = self.row()
            wanted = select_id if select_id is not None else (current.id if current else None)
            self._rows = patient_store.list_patients(self._tab.ctx.db, self._tab.user)
            names = self._names()
            keep = [patient_label(p) for p in self._rows if p.id == wanted]
            self.patient.options = tuple(names)
            self.patient.value = keep[0] if keep else names[0]

    def _chosen(self) -> None:
        with self._tab.patient_change:  # one at a time, each for the patient chosen by then
            row = self.row()
            signins.show_patient(self._tab.ctx.db, self._tab.signin_id,
                                 None if row is None else row.id)  # fmt: skip
            self._on_chosen()


class NewPatientForm:
    """The New patient folder: code, mass and height typed in; ``on_added(patient_id)``
    once the patient is in the database (the chooser shows it)."""

    def __init__(self, tab: Tab, on_added: Callable[[int], None]) -> None:
        self._tab, self._on_added = tab, on_added
        gui = tab.client.gui
        self.code = gui.add_text("code", "", hint="pseudonymous, e.g. P-017")
        mass_hint = f"{MASS_RANGE_KG[0]:g}-{MASS_RANGE_KG[1]:g} kg"
        self.mass = gui.add_text("mass (kg)", "75", hint=mass_hint)
        height_hint = f"{HEIGHT_RANGE_M[0]:g}-{HEIGHT_RANGE_M[1]:g} m"
        self.height = gui.add_text("height (m)", "1.75", hint=height_hint)
        self.add = gui.add_button("Add patient")
        self.add.on_click(tab.act(self._add))
        for box in (self.code, self.mass, self.height):
            box.on_update(tab.touches.note)  # these too can overtake an episode control

    def _add(self) -> None:
        """A new patient of this clinician, from the form; shown at once."""
        numbers, errors = [], []
        boxes = ((self.mass, "mass (kg)", MASS_RANGE_KG),
                 (self.height, "height (m)", HEIGHT_RANGE_M))  # fmt: skip
        for box, label, (low, high) in boxes:
            try:
                numbers.append(typed_number(box, label, low, high))
            except ValueError as exc:
                errors.append(str(exc))
        if errors:  # both boxes' errors at once, not one after the other
            self._tab.notify("Patient not added", "; ".join(errors), error=True)
            return
        mass, height = numbers
        try:
            p = patient_store.create_patient(
                self._tab.ctx.db, self._tab.user, code=self.code.value.strip(), mass_kg=mass,
                height_m=height,
            )  # fmt: skip
        except (ValueError, SessionsError) as exc:  # a box empty or out of range, a taken code
            self._tab.notify("Patient not added", str(exc), error=True)
            return
        self.code.value = ""
        self._tab.notify("Patient added", f"{p.code}: {p.mass_kg:g} kg, {p.height_m:g} m")
        self._on_added(p.id)
