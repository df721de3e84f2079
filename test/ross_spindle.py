"""The spindle's shaft, disks and bearing rows as a ROSS rotor (ross-rotordynamics 2.3.0), element
for element as our FE model has them: the independent reference of test/test_flexible_ross.py
and bench/bench_ross_time.py. ROSS itself is imported by the caller (its import takes ~20 s)."""

K_BEARING = 5.0e7          # N/m per bearing row: modes of the rotor on its bearings and bending
C_BEARING = 300.0          # N s/m


def ross_rotor(rs, ours, geometry, model, k=K_BEARING, c=C_BEARING):
    """(ROSS rotor, bearing nodes) of our ``ours`` (fe.RotorFE) on linear isotropic rows."""
    mat = model.shaft_material
    steel = rs.Material(name='steel_45_spindle_sim', rho=mat.rho, E=mat.E, Poisson=mat.nu)
    m = ours.mesh
    shaft = [rs.ShaftElement(L=float(m.z[i + 1] - m.z[i]), idl=float(m.inner_d[i]),
                             odl=float(m.outer_d[i]), material=steel, n=i)
             for i in range(m.n_nodes - 1)]
    disks = [rs.DiskElement(n=d.node, m=d.mass, Id=d.Id, Ip=d.Ip) for d in ours.disks]
    nodes = [m.node_at(z) for zs in geometry.bearings.values() for z in zs]
    bearings = [rs.BearingElement(n=n, kxx=k, cxx=c) for n in nodes]
    return rs.Rotor(shaft, disks, bearings), nodes
