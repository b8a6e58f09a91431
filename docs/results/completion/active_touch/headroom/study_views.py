"""The simulated views every headroom script runs on (live protocol), one place for all."""
from visuotactile.dataset.build import load_spec, mesh_specs
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views


def study_views(meshdir, indices=None, n_views=2, seed=11, moves=1):
    """Yield ``(oi, spec, scene, view)`` for the meshes of ``meshdir`` at places ``indices``
    (all if None), ``n_views`` live-protocol views each with the view seed ``[seed, oi]``
    (``evaluate``'s views when ``seed`` is 0 and ``moves`` its moves)."""
    sensing = protocol_sensing("live", moves=moves)
    for oi, spec in enumerate(mesh_specs(meshdir)):
        if indices is not None and oi not in indices:
            continue
        mesh = load_spec(spec)[0]
        scene = ObjectScene(spec.name, mesh)
        for view in simulate_views(spec.name, mesh, n_views, seed=[seed, oi], sensing=sensing,
                                   scene=scene):
            yield oi, spec, scene, view
