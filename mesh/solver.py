"""`MeshSolver`: the paper's discrete T-scheme membrane (S-2) behind the driver protocol
of `oddmem.driver` (DESIGN 3.4, 4.2).

Units: lattice spacing 1, k_B = 1. State: vertex positions (N, 3) (never wrapped; all
geometry is minimum-image in the current box s(t) L_x by s(t) L_y), the last noise draw
R_n (BAOAB-limit memory), the box scale s, the step counter and the RNG key.

Reported wavevectors and area refer to the reference lattice (s = 1): qx = 2 pi k / n_x,
qy = 2 pi l / (n_y sqrt 3 / 2), area = n_x n_y sqrt 3 / 2. Displacements are measured
in the current box, u = r_xy - s rbar_xy (DESIGN 3.3), f = z.
"""
from __future__ import annotations

import numba
import numpy as np

from oddmem.limits import driver_spectra_bytes
from oddmem.rng import seed_sequence

from . import kernels as K
from . import timestep as T
from .exponential import InplanePropagator
from .folds import FoldCounter
from .precondition import (LatticePreconditioner, MeasuredFactors, factors_of_scene,
                           lattice_symbols)
from .sheet import Sheet

DEGENERATE_RATIO = 1e-3  # det g / det gb below this: degenerate face
PARALLEL_MIN_VERTICES = 1024


class MeshSolver(Sheet):
    def __init__(self, scene):
        """The scene's dt is not checked here: `oddmem.solvers.validate` refuses one above
        the lattice's exact linear limit (`mesh.stability.check_linear_dt`) before a run
        builds its solver."""
        m, nz, r = scene.model, scene.noise, scene.run
        self.threads = max(1, min(r.threads, numba.config.NUMBA_NUM_THREADS))
        numba.set_num_threads(self.threads)
        super().__init__(scene)  # lattice, face law, positions, force buffers
        lat = self.lat
        self.dt = r.dt
        self.integrator = T.integrator_for(scene)  # the time-stepping scheme
        b = scene.barostat
        bulk = scene.lam_continuum + m.mu  # 2-D bulk modulus of the linear sheet
        self.baro = K.Barostat(on=b is not None,
                               rate=0.0 if b is None else self.dt / (2.0 * b.tau * bulk),
                               target=0.0 if b is None else b.target, n_kT=self.n * nz.kT,
                               area_ref=lat.area)
        # state
        # independent streams: SeedSequence(seed, spawn_key=(stream,)) as oddmem.rng
        seeds = seed_sequence(r.seed, (getattr(r, "stream", 0),)).generate_state(
            2, np.uint64)
        self.key = np.uint64(seeds[0])
        self.noise = np.zeros((2, self.n, 3))
        # R_0 of the BAOAB limit: an independent stream (second key)
        T.start_memory(self.integrator, self.noise, seeds[1], lat.nx, self.work.uniforms)
        self.step_count = 0
        self.folds = FoldCounter(self.dt, r.check_every)  # thermal folds: counted (mesh.folds)
        # threads start-up costs more than it saves below about this many vertices
        self.parallel = self.threads > 1 and self.n >= PARALLEL_MIN_VERTICES
        self.precond = self.measured = self.expo = None
        if scene.acceleration is not None:
            self._set_up_acceleration()
        if scene.mesh.inplane == "exponential":
            # in-plane linear drift integrated exactly per lattice mode (mesh.exponential)
            self.expo = InplanePropagator(scene)

    def _set_up_acceleration(self):
        """Fourier acceleration ([acceleration], mesh.precondition): the bare lattice
        factors a_u, a_f, or (reference = "measured") a = 1 until the equilibration's
        spectra set them; the noise memory holds P^(1/2) R_n instead of R_n."""
        acc = self.scene.acceleration
        H = lattice_symbols(self.scene)  # dt and stability: mesh.stability.check_linear_dt
        one = np.ones(H.shape[:2])
        self.measured = None
        if acc.reference == "measured":
            self.measured = MeasuredFactors(self.scene, H)
            a_u, a_f = one, one
        else:
            a_u, a_f = factors_of_scene(self.scene, H)
        self.precond = LatticePreconditioner(a_u, a_f)
        self.raw_noise = np.zeros((self.n, 3))
        if self.integrator.noise_mode == T.NOISE_BAOAB:
            self.noise[0] = self._preconditioned_noise(self.noise[0])

    def _measure(self):
        """reference = "measured", during equilibration: sample, update at window ends."""
        m, step = self.measured, self.step_count
        if m.wants_sample(step):
            K.unpack_positions(self.P, self.lat.nx, self.pos)
            f, u = self.displacements()
            m.add(self.dft(f), np.stack([self.dft(u[:, 0]), self.dft(u[:, 1])], -1))
        if m.window_ends(step):
            self.precond.set_factors(*m.factors())

    def _preconditioned_noise(self, raw):
        """P^(1/2) R for normals R (N, 3) (rows x, y with a_u, z with a_f)."""
        pc = self.precond
        pc.buf[...] = 0.0
        pc.buf[1] = (raw[:, 0] + 1j * raw[:, 1]).reshape(pc.ny, pc.nx)
        pc.buf[3] = raw[:, 2].reshape(pc.ny, pc.nx)
        pc.apply()
        out = np.empty_like(raw)
        out[:, 0] = pc.buf[1].real.ravel()
        out[:, 1] = pc.buf[1].imag.ravel()
        out[:, 2] = pc.buf[3].real.ravel()
        return out

    def run_datasets(self):
        """Datasets the run file records (every commit): the fold counts (mesh.folds) and
        the acceleration factors."""
        out = self.folds.datasets()
        if self.precond is not None:
            out.update({"acceleration/a_f": self.precond.a_f,
                        "acceleration/a_u": self.precond.a_u})
        return out

    # --- time stepping -------------------------------------------------------------------
    def advance(self, n_steps):
        """n_steps time steps in one compiled loop (no Python per step; accelerated:
        two compiled calls and the pre-planned transforms per step)."""
        if self.precond is not None:
            self._advance_accelerated(n_steps)
            return
        if self.expo is not None:
            self._advance_exponential(n_steps)
            return
        plain = T.plain  # the bundles as plain tuples: cheaper to pass (mesh.timestep)
        self.box_scale, self.step_count = T.advance(
            n_steps, self.parallel, self.pos, self.P, self.lat.nx, self.box0,
            self.box_scale, plain(self.material), plain(self.baro), plain(self.integrator),
            self.noise, self.key, self.step_count, plain(self.work))

    def _advance_accelerated(self, n_steps):
        """[acceleration]: forces and this step's normals R_{n+1} (raw, into raw_noise),
        the preconditioner's transforms (mesh.precondition), the update, which keeps
        Q R_{n+1} in the noise memory (mesh.timestep.accelerated_update)."""
        update = T.accelerated_update if self.parallel else T.accelerated_update_serial
        self._advance_transformed(n_steps, self.precond, update, self.raw_noise)

    def _advance_exponential(self, n_steps):
        """[mesh] inplane = "exponential": forces and this step's normals (the raw
        R_{n+1} straight into the noise memory), the propagator's in-plane transforms,
        the update (mesh.exponential, mesh.timestep.exponential_update)."""
        update = T.exponential_update if self.parallel else T.exponential_update_serial
        self._advance_transformed(n_steps, self.expo, update, None)

    def _advance_transformed(self, n_steps, transform, update, raw_noise):
        """The step loop of both: `accelerated_forces` loads transform.buf with the forces
        and this step's normals (into raw_noise, or, if None, into this step's noise
        memory), transform.apply(), then update; with reference = "measured", the
        measurement after each step of the equilibration."""
        lat = self.lat
        K.pack_positions(self.pos, lat.nx, self.P)
        material, baro, work = T.plain(self.material), T.plain(self.baro), T.plain(self.work)
        integrator = T.plain(self.integrator)
        for _ in range(n_steps):
            step = self.step_count
            old, new = self.noise[step % 2], self.noise[(step + 1) % 2]
            scale = T.accelerated_forces(
                self.parallel, self.P, lat.nx, self.box0, self.box_scale, material, baro,
                self.integrator.noise_mode, self.key, step, work,
                new if raw_noise is None else raw_noise, transform.buf)
            transform.apply()
            update(self.P, transform.buf, lat.nx, integrator, old, new, scale)
            self.box_scale *= scale
            self.step_count = step + 1
            if self.measured is not None and self.step_count <= self.measured.end:
                self._measure()
        K.unpack_positions(self.P, lat.nx, self.pos)

    def step(self):
        self.advance(1)

    # --- diagnostics ---------------------------------------------------------------------
    def check(self):
        """None, or a message naming the first bad vertex / face and the probable cause.
        Folded hinges (n_I . n_J < FOLD_COS) are counted by self.folds and fail only
        when they persist (mesh.folds)."""
        bad = ~np.isfinite(self.pos).all(axis=1)
        if bad.any():
            return (f"non-finite position of vertex {int(np.argmax(bad))}; probable cause: "
                    "dt too large for these moduli at this temperature (docs/mesh.md, "
                    "'Time step stability'), or a sheet only marginally stable at this "
                    "kT (e.g. lam + 2 mu < 0 held up by odd moduli)")
        lat = self.lat
        self._passes(self.pos)
        det_ratio = 1.0 / (self.face_normal[:, 3] ** 2 * self.gbar[3])  # det g / det gb
        f = int(np.argmin(det_ratio))
        if not det_ratio[f] > DEGENERATE_RATIO:
            return (f"face {f} degenerate (det g / det gb = {det_ratio[f]:.3g}); probable "
                    "cause: dt too large or temperature too high for the area stiffness "
                    "(raise [mesh] C2 or lower dt)")
        n = self.face_normal[:, :3]
        cos = np.einsum("ek,ek->e", n[lat.edge_faces[:, 0]], n[lat.edge_faces[:, 1]])
        e = int(np.argmin(cos))
        return self.folds.record(self.step_count, cos[e],
                                 (int(lat.edge_faces[e, 0]), int(lat.edge_faces[e, 1])))

    # --- spectra ---------------------------------------------------------------------------
    def displacements(self):
        """f = z and u = r_xy - s rbar_xy (minimum image about vertex 0's displacement, so
        a drifting centre of mass never wraps part of the sheet)."""
        d = self.pos[:, :2] - self.box_scale * self.lat.ref[:, :2]
        box = self.box0 * self.box_scale
        d0 = d[0].copy()
        u = d0 + (d - d0) - box * np.rint((d - d0) / box)
        return self.pos[:, 2], u

    def new_accumulator(self):
        ny, nx = self.lat.ny, self.lat.nx
        return {"ff": np.zeros((ny, nx)), "uu": np.zeros((ny, nx, 2, 2), complex),
                "pressure": np.zeros(1),
                # s^2 of the barostat's box: the driver writes its mean to
                # /means/area_scale (the actual box is s L_ref; compare's fits use it)
                "area_scale": np.zeros(1)}

    def accumulate(self, acc):
        f, u = self.displacements()
        fq = self.dft(f)
        uq = np.stack([self.dft(u[:, 0]), self.dft(u[:, 1])], -1)
        acc["ff"] += (fq * fq.conj()).real
        acc["uu"] += uq[..., :, None] * uq[..., None, :].conj()
        acc["pressure"][0] += self.pressure()
        acc["area_scale"][0] += self.box_scale ** 2

    def full_spectra(self, acc, n):
        ff = acc["ff"] / n
        uu = acc["uu"] / n
        ff[0, 0] = 0.0
        uu[0, 0] = 0.0
        return ff, uu

    # --- state -----------------------------------------------------------------------------
    def state(self):
        arrays = {"positions": self.pos.copy(), "noise": self.noise.copy()}
        extra_attrs = {}
        if self.measured is not None:
            arrays["acceleration_a_u"] = self.precond.a_u.copy()
            arrays["acceleration_a_f"] = self.precond.a_f.copy()
            more, extra_attrs = self.measured.state()
            arrays.update(more)
        attrs = {"box_scale": float(self.box_scale), "mesh_step": int(self.step_count),
                 "rng": {"kind": "splitmix64-counter-ziggurat", "key": str(int(self.key)),
                         "seed": int(self.scene.run.seed),
                         "stream": int(getattr(self.scene.run, "stream", 0)),
                         "position": int(self.step_count) * 3 * self.n}}
        attrs.update(self.folds.state())
        attrs.update(extra_attrs)
        return arrays, attrs

    def set_state(self, arrays, attrs):
        self.pos[...] = arrays["positions"]
        self.noise[...] = arrays["noise"]
        self.box_scale = float(attrs["box_scale"])
        self.step_count = int(attrs["mesh_step"])
        self.key = np.uint64(int(attrs["rng"]["key"]))
        self.folds.set_state(attrs)
        if self.measured is not None:
            self.precond.set_factors(arrays["acceleration_a_u"], arrays["acceleration_a_f"])
            self.measured.set_state(arrays, attrs)

    def snapshot(self):
        return {"positions": self.pos.copy(), "box_scale": np.array(self.box_scale)}


# build_lattice's Python tables beyond its arrays (the dict of the 6N directed edges and
# faces.tolist() in mesh.lattice.dihedral_pairs), at their peak: measured with tracemalloc
# at 64^2 and 128^2 vertices
LATTICE_BUILD_BYTES_PER_VERTEX = 850
# [mesh] inplane = "exponential": buf (4 complex), G and B (2 x 4 complex), the packed
# symbols (4 complex), scratch, phase and its inverse (3 complex), partner (int64), and at
# set-up the symbol H (9 complex)
EXPONENTIAL_BYTES_PER_VERTEX = (4 + 8 + 4 + 3 + 9) * 16 + 8


def memory_estimate(scene):
    """Bytes that MeshSolver(scene) and the driver will hold, counted per vertex from the
    arrays __init__ and mesh.lattice allocate (keep the two in step; tests/test_bad_inputs.py
    compares this with tracemalloc's peak while a solver is built), without allocating
    anything. The command line refuses a scene whose estimate exceeds the available
    memory (oddmem.limits)."""
    nx, ny = scene.domain.n
    i8 = f8 = 8
    per_vertex = (3 * f8                   # lattice.ref
                  + 2 * 3 * i8             # faces (2N, 3)
                  + 3 * 4 * i8             # edges (3N, 4)
                  + 3 * 2 * i8             # edge_faces (3N, 2)
                  + 6 * 2 * i8             # vertex_faces (N, 6, 2)
                  + 12 * 2 * i8            # vertex_edges (N, 12, 2)
                  + 2 * 3 * i8             # face_neighbours (2N, 3)
                  + 3 * f8                 # pos
                  + 2 * 3 * f8             # noise (2, N, 3)
                  + 3 * f8                 # uniforms (ny, 3 nx)
                  + (3 + 12 + 12 + 2 + 3) * f8   # P, NRM, FF, VIR, SC stencil buffers
                  + 2 * 6 * f8             # face_force (2N, 6)
                  + 2 * 4 * f8             # face_normal (2N, 4)
                  + 16                     # TriangularDFT.row_phase (ny, nx) complex
                  + LATTICE_BUILD_BYTES_PER_VERTEX)
    if scene.mesh.inplane == "exponential":  # mesh.exponential.InplanePropagator
        per_vertex += EXPONENTIAL_BYTES_PER_VERTEX
    return nx * ny * per_vertex + driver_spectra_bytes(nx * ny, nx * ny)
