"""The sports piste ships, by name: `foil`, `epee`, `sabre`, `foil_bout` (see `piste.shipped`)."""

from __future__ import annotations

from piste.shipped import SPORTS, sport_path

__all__ = ["SPORTS", "sport_path"]
