"""The firmware resource report in words: RAM per item, CPU per task, load against the tick."""

from __future__ import annotations

from typing import Any

from firmware_model.app.cycles import ATD_SEQUENCE
from firmware_model.chip.atd import ATD_CLOCK_HZ, Atd


def format_fw_report(fw: dict[str, Any], preset: str, cells: list[dict[str, int]], adc_bits: int = 10,
                     scopes: tuple[str, str, dict[str, Any]] | None = None) -> str:
    """The report; `scopes` (this flight's scope of the update laws' Gamma-free terms, the other one, and
    the other's report on the same flight) adds what switching costs in cycles."""
    ram = fw["ram"]
    head = f"MC9S12XDP512 at {fw['bus_hz'] / 1e6:g} MHz, preset {preset}, {fw['arith']}-point controller"
    lines = [head, "",
             f"RAM {fw['ram_bytes']} of {fw['ram_limit_bytes']} bytes "
             f"({fw['ram_bytes'] / fw['ram_limit_bytes'] * 100:.1f}%), {fw['ram_free_bytes']} bytes free"]
    for k, v in ram.items():
        if k not in ("total", "per_slot_bits"):
            lines.append(f"  {k:<20} {v:>7} bytes")
    word = (ram["per_slot_bits"] - 17) // 2
    lines.append(f"  (a CMAC slot is {ram['per_slot_bits']} bits: {word}-bit w and p, 16-bit tag, "
                 "shared bit)")
    used = ", ".join(f"{c['used']}/{c['size']}" for c in cells)
    lines += [f"  cells used per channel: {used}", ""]
    budget = fw["tick_cycles_budget"]
    lines.append(f"CPU per {budget / fw['bus_hz'] * 1e3:g} ms tick ({budget:.0f} cycles): "
                 f"worst {fw['cpu_load_max'] * 100:.2f}%, "
                 f"mean {fw['cpu_load_mean'] * 100:.2f}%; "
                 f"{100 - fw['cpu_load_max'] * 100:.1f}% left at worst")
    lines.append(f"  {'task':<12} {'runs':>7} {'worst cycles':>13} {'mean cycles':>12} "
                 f"{'worst % of tick':>16}")
    for task, t in fw["tasks"].items():
        lines.append(f"  {task:<12} {t['runs']:>7} {t['cycles_worst']:>13} {t['cycles_mean']:>12.0f} "
                     f"{t['cycles_worst'] / budget * 100:>15.2f}%")
    if scopes is not None:
        mine, other, fw2 = scopes
        what = {"active": "the activated weights", "all": "every allocated weight (the whole vectors)"}
        d = fw2["tick_cycles_worst"] - fw["tick_cycles_worst"]
        lines += ["", f"the update laws' Gamma-free terms act on {what[mine]} (scope {mine});",
                  f"  on {what[other]} (--set scope={other}) the worst tick takes "
                  f"{fw2['tick_cycles_worst']} cycles: {d:+d} ({d / budget * 100:+.2f}% of the tick)"]
    atd = Atd(bits=adc_bits)
    lines += ["", f"ATD {adc_bits}-bit at {ATD_CLOCK_HZ / 1e6:g} MHz: a sequence of the {ATD_SEQUENCE} wired "
              f"channels converts in {atd.sequence_us(ATD_SEQUENCE):g} us; its ISR "
              f"{fw['tasks']['atd']['cycles_worst']} cycles a sample"]
    lines += ["", f"overflows (saturations counted): {fw['overflows']}; "
              f"ATD inputs clipped: {fw['atd_clipped']}"]
    if fw.get("cycles_note"):
        lines.append(fw["cycles_note"])
    return "\n".join(lines)
