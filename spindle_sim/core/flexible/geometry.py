"""The flexible rotor's geometry (config/flexible_rotor.yaml) and its FE assembly."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..params import SpindleModel, config_dir
from . import fe


@dataclass(frozen=True, eq=False)          # hashed by identity (caches)
class Geometry:
    """The parsed geometry file, SI (see config/flexible_rotor.yaml for every value's source)."""

    sections: tuple               # ((z0, z1, outer_d, inner_d), ...)
    max_element_length: float
    bearings: dict                # side ('left' front, 'right' rear) -> (z, z) of its two rows
    disks: tuple                  # dicts: name, z, width, outer_d, inner_d, mass ('rest'|kg)
    total_rotor_mass: float
    stations: dict                # name -> z (first = default probe)
    unbalance_planes: tuple       # ((z, share, phase rad), ...)
    cutoff_hz: float
    source: str = ''

    def points(self) -> list:
        pts = [z for zs in self.bearings.values() for z in zs]
        pts += [d['z'] for d in self.disks] + list(self.stations.values())
        pts += [p[0] for p in self.unbalance_planes]
        return pts


def load_geometry(path: str | os.PathLike | None = None) -> Geometry:
    import yaml
    path = Path(path) if path else config_dir() / 'flexible_rotor.yaml'
    with open(path, encoding='utf-8') as f:
        cfg = yaml.safe_load(f)
    try:
        s, d, u = cfg['shaft'], cfg['disks'], cfg['unbalance']
        return Geometry(
            sections=tuple(tuple(float(v) for v in row) for row in s['sections']),
            max_element_length=float(s['max_element_length']),
            bearings={'left': tuple(map(float, cfg['bearings']['front'])),
                      'right': tuple(map(float, cfg['bearings']['rear']))},
            disks=tuple(dict(name=str(k['name']), z=float(k['z']), width=float(k['width']),
                             outer_d=float(k['outer_d']), inner_d=float(k['inner_d']),
                             mass=k.get('mass', None)) for k in d if isinstance(k, dict)),
            total_rotor_mass=float(cfg['total_rotor_mass']),
            stations={str(k): float(v) for k, v in cfg['stations'].items()},
            unbalance_planes=tuple((float(p['z']), float(p['share']),
                                    math.radians(float(p.get('phase_deg', 0.0))))
                                   for p in u['planes']),
            cutoff_hz=float(cfg['reduction']['cutoff_hz']), source=str(path))
    except (KeyError, TypeError, ValueError, StopIteration) as e:
        raise ValueError(f'{path}: missing or malformed entry {e}') from None


def disk_inertia(mass: float, width: float, outer_d: float, inner_d: float) -> tuple:
    """(I_d, I_p) of a hollow cylinder of ``mass`` about its own centre."""
    r2 = (outer_d / 2) ** 2 + (inner_d / 2) ** 2
    return mass * (3 * r2 + width ** 2) / 12.0, mass * r2 / 2.0


def disk_masses(geometry: Geometry, shaft_mass: float, rho: float) -> list:
    """Mass of each disk: a number as given, none given: a solid ring of its size (density
    ``rho``), 'rest': the paper's total rotor mass less the shaft and the other disks."""
    masses = [None if d['mass'] == 'rest' else
              (ring_mass(d, rho) if d['mass'] is None else float(d['mass']))
              for d in geometry.disks]
    if masses.count(None) > 1:
        raise ValueError('at most one disk may take the "rest" of the rotor mass')
    if None in masses:
        known = shaft_mass + sum(m for m in masses if m is not None)
        rest = geometry.total_rotor_mass - known
        if rest <= 0:
            raise ValueError(f'the shaft and the other disks already weigh {known:.3f} kg of '
                             f'the {geometry.total_rotor_mass} kg rotor')
        masses[masses.index(None)] = rest
    return masses


def build_fe(geometry: Geometry, model: SpindleModel, shear=True, rotary=True,
             gyroscopic=True) -> fe.RotorFE:
    """The free rotor (shaft + disks) of ``geometry`` in ``model``'s shaft material."""
    mat = model.shaft_material
    m = fe.mesh(geometry.sections, geometry.points(), geometry.max_element_length, mat.E,
                mat.nu, mat.rho)
    disks = []
    for d, mass in zip(geometry.disks, disk_masses(geometry, m.mass, mat.rho)):
        Id, Ip = disk_inertia(mass, d['width'], d['outer_d'], d['inner_d'])
        disks.append(fe.Disk(d['name'], m.node_at(d['z']), mass, Id, Ip))
    return fe.assemble(m, disks, shear, rotary, gyroscopic)


def ring_mass(d: dict, rho: float) -> float:
    """Mass of a solid ring of a disk entry's width and diameters (density ``rho``)."""
    return rho * math.pi / 4 * (d['outer_d'] ** 2 - d['inner_d'] ** 2) * d['width']


def default_geometry() -> Geometry:
    return load_geometry()


__all__ = ['Geometry', 'load_geometry', 'build_fe', 'disk_inertia', 'disk_masses', 'ring_mass']
