"""Remeshing for augmentation and evaluation, with labels moved across.

Simulated garments have seams exactly on mesh edges where two panel
triangulations meet; scans and other exporters do not.  Two ways to get a copy
whose seams no longer follow mesh edges, labels from the nearest face:

- :func:`remesh` (training augmentation): edge-collapse decimation, then one
  subdivision.  Cheap and any density, but the collapse also moves the mesh's own
  edges (hems, necklines) by up to about a coarse edge and leaves them wavy.
- :func:`isotropic_remesh` (benchmarks): Botsch and Kobbelt's isotropic remeshing
  (gpytoolbox) at the garment's own edge length, the surface and its open edges
  kept, labels from the original's nearest face: what a scan or another
  exporter's mesh of the same garment looks like.
"""

from __future__ import annotations

import time

import numpy as np

from garment_studio.mesh.garment import Garment


def nearest_faces(source: Garment, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k,) int64 index of the source face nearest to each new face's centroid (libigl AABB tree)."""
    import igl

    cen = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)].mean(axis=1)
    _, nearest, _ = igl.point_mesh_squared_distance(
        np.ascontiguousarray(cen),
        np.asfortranarray(source.vertices),
        np.asfortranarray(source.faces.astype(np.int32)),
    )
    return np.asarray(nearest, dtype=np.int64)


# Faces interpolated at a time by transfer_face_values (bounds its memory).
TRANSFER_CHUNK = 100_000


def transfer_face_values(source: Garment, values: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-face ``values`` (m, k) of ``source`` interpolated at the centroids of another mesh's faces.

    The values are averaged to the source's vertices (area weighted) and
    interpolated linearly inside the nearest source face, so they vary
    smoothly over the new mesh instead of in steps of the source's faces:
    where the new mesh is finer, a boundary drawn on them (argmax) is a smooth
    line rather than a staircase of coarse triangles.
    """
    import igl
    import scipy.sparse as sp

    V = np.asfortranarray(source.vertices, dtype=np.float64)
    F = np.asarray(source.faces, dtype=np.int64)
    values = np.asarray(values, dtype=np.float64)
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    incidence = sp.csr_matrix(
        (np.repeat(area, 3), (F.reshape(-1), np.repeat(np.arange(len(F)), 3))), shape=(len(V), len(F))
    )
    at_vertex = (incidence @ values) / np.maximum(np.asarray(incidence.sum(axis=1)), 1e-300)
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    F32 = np.asfortranarray(F.astype(np.int32))
    out = np.empty((len(faces), values.shape[1]))
    # In chunks: the (faces, 3, k) corner values would take 2 GB on a million faces.
    for start in range(0, len(faces), TRANSFER_CHUNK):
        chunk = slice(start, start + TRANSFER_CHUNK)
        cen = np.ascontiguousarray(vertices[faces[chunk]].mean(axis=1))
        _, nearest, closest = igl.point_mesh_squared_distance(cen, V, F32)
        tri = F[np.asarray(nearest, dtype=np.int64)]
        bary = igl.barycentric_coordinates(
            np.ascontiguousarray(closest), *(np.ascontiguousarray(V[tri[:, k]]) for k in range(3))
        )
        bary = np.clip(np.asarray(bary), 0.0, 1.0)
        bary /= np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)
        out[chunk] = np.einsum("ik,ikc->ic", bary, at_vertex[tri])
    return out


def transfer_labels(source: Garment, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k,) int64 label of the source face nearest to each new face's centroid."""
    if source.labels is None:
        raise ValueError("The parameter `source` has no labels to transfer")
    return source.labels[nearest_faces(source, vertices, faces)]


def _rebuild(garment: Garment, vertices, faces) -> Garment:
    faces = np.asarray(faces, dtype=np.int64)
    labels = transfer_labels(garment, vertices, faces) if garment.labels is not None else None
    return Garment(
        vertices=np.asarray(vertices, dtype=np.float64),
        faces=faces,
        labels=labels,
        label_names=garment.label_names,
        units=garment.units,
        up=garment.up,
        front=garment.front,
        source=garment.source,
    )


class RemeshError(RuntimeError):
    """Remeshing failed or ran past its time limit."""


def _decimate_child(conn, V, F, n, memory_bytes):
    import os
    import resource

    import igl

    # Die with the parent (a worker stopped mid-decimation must not leave this running;
    # the signal follows the forking thread, which waits for the child anyway).
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux
    # Bound the child's memory: on some meshes libigl's collapse loop never ends and
    # grows.  The forked child starts with the parent's address space (the app's is
    # gigabytes), so the bound is on top of that.
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            current = int(statm.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        resource.setrlimit(resource.RLIMIT_AS, (current + memory_bytes, current + memory_bytes))
    except (OSError, ValueError):
        pass  # no /proc (not Linux): the time limit still holds
    try:
        U, G, _J, _I = igl.decimate(V, F, n)
        conn.send((np.asarray(U), np.asarray(G)))
    except BaseException as exc:  # report any failure to the parent instead of dying silently
        conn.send(exc)


def decimate(garment: Garment, n_faces: int, timeout: float = 20.0) -> Garment:
    """Edge-collapse decimation to about ``n_faces`` faces (libigl), labels transferred.

    libigl's ``decimate`` never returns on some garments (seen on a corpus
    t-shirt with a collar: it loops and allocates gigabytes), so it runs in a
    forked child with a time and memory limit; past them :class:`RemeshError`.
    """
    steps = decimate_steps(garment, n_faces, timeout)
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


def decimate_steps(garment: Garment, n_faces: int, timeout: float = 20.0, poll: float = 0.1):
    """:func:`decimate` as a generator: yields None every ``poll`` seconds while the
    child works and returns the decimated garment; closing it stops the child."""
    import multiprocessing as mp
    import os
    import signal

    if n_faces >= garment.n_faces:
        return garment
    V = np.asfortranarray(garment.vertices)
    F = np.asfortranarray(garment.faces.astype(np.int32))
    receive, send = mp.Pipe(duplex=False)
    memory = int(1.5e9 + 100 * (V.nbytes + F.nbytes))
    # A bare fork rather than multiprocessing.Process: the app segments in a
    # daemonic worker process, and multiprocessing refuses children there.
    pid = os.fork()
    if pid == 0:
        try:
            receive.close()
            _decimate_child(send, V, F, int(n_faces), memory)
        finally:
            os._exit(0)
    send.close()
    deadline = time.monotonic() + timeout
    try:
        while not receive.poll(poll):
            if time.monotonic() > deadline:
                raise RemeshError(f"decimation to {n_faces} faces did not finish within {timeout:.0f} s")
            yield
        result = receive.recv()
    except EOFError:
        raise RemeshError("decimation failed: its process died (out of memory?)") from None
    finally:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)
        receive.close()
    if isinstance(result, BaseException):
        raise RemeshError(f"decimation failed: {result}")
    return _rebuild(garment, *result)


def subdivide(garment: Garment, times: int = 1) -> Garment:
    """Midpoint subdivision (each triangle into four), labels transferred."""
    import igl

    V, F = np.asfortranarray(garment.vertices), np.asfortranarray(garment.faces.astype(np.int32))
    U, G = igl.upsample(V, F, int(times))
    return _rebuild(garment, U, G)


def isotropic_remesher_missing() -> str | None:
    """Why :func:`isotropic_remesh` cannot run here (gpytoolbox not installed), or None."""
    import importlib.util

    if importlib.util.find_spec("gpytoolbox") is None:
        return "isotropic remeshing needs gpytoolbox (the bench extra): pip install gpytoolbox"
    return None


def isotropic_remesh(garment: Garment, edge_length: float | None = None, iterations: int = 10) -> Garment:
    """A copy remeshed isotropically (Botsch and Kobbelt, gpytoolbox's ``remesh_botsch``):
    about ``edge_length`` long edges (in the garment's units; default its median edge), new
    vertices projected onto the surface, the open edges' vertices kept; labels
    from the nearest face of the original.  Needs the ``bench`` extra (gpytoolbox)."""
    if (missing := isotropic_remesher_missing()) is not None:
        raise RemeshError(missing)
    import gpytoolbox

    V = np.asarray(garment.vertices, dtype=np.float64)
    F = np.asarray(garment.faces, dtype=np.int32)
    if edge_length is None:
        edges = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        edge_length = float(np.median(np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)))
    try:
        U, G = gpytoolbox.remesh_botsch(V, F, i=int(iterations), h=float(edge_length), project=True)
    except Exception as exc:  # noqa: BLE001 - any failure of the C++ remesher is a RemeshError
        raise RemeshError(f"isotropic remeshing failed: {exc}") from None
    return _rebuild(garment, U, G)


def remesh(garment: Garment, density: float = 1.0) -> Garment:
    """A copy whose seams no longer follow mesh edges, with about ``density`` times the faces.

    Decimates to a quarter of the target, then subdivides once: the collapse moves
    vertices off the seams, the subdivision brings the density back.
    """
    target = max(int(garment.n_faces * density / 4), 200)
    return subdivide(decimate(garment, target), 1)
