//! Particle state as a structure of arrays. Fluid particles come first (`0..nf`), boundary
//! particles after them (`nf..n`), so one position array feeds the neighbour search and a
//! pair's kind is a comparison of its index with `nf`.

/// What a boundary particle belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Owner {
    /// A fixed solid, by its index in the scene.
    Solid(u32),
    /// A moving block, by its index in the bodies.
    Body(u32),
}

/// Per-fluid-particle flag set by the free-surface detection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum SurfaceFlag {
    #[default]
    Interior = 0,
    /// On the free surface: Dirichlet P = 0.
    Surface = 1,
    /// Too few neighbours to be part of the flow: ballistic, P = 0.
    Isolated = 2,
}

/// Serialisable whole: a checkpoint saves every array (`sim::checkpoint`).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Number of fluid particles.
    pub nf: usize,
    /// Positions (m), fluid then boundary.
    pub pos: Vec<[f64; 2]>,
    /// Velocities (m/s): fluid velocity, or the boundary particle's rigid-body velocity.
    pub vel: Vec<[f64; 2]>,
    /// Pressure (Pa) of the fluid particles.
    pub p: Vec<f64>,
    /// Density (kg/m³) of the fluid particles (ρ0 in the modified scheme; ρ* in the paper's).
    pub rho: Vec<f64>,
    pub flag: Vec<SurfaceFlag>,
    /// Acceleration of the fluid particles over the last step (m/s²).
    pub acc: Vec<[f64; 2]>,
    /// Acceleration of the boundary particles (m/s²), indexed by `w − nf`.
    pub wall_acc: Vec<[f64; 2]>,
    /// Unit normal into the fluid of the wall a boundary particle was sampled from.
    pub wall_normal: Vec<[f64; 2]>,
    /// Depth of a boundary particle below its wall surface (m).
    pub wall_depth: Vec<f64>,
    pub wall_owner: Vec<Owner>,
    /// Body-frame position of body particles (for fixed solids, the world position).
    pub wall_local: Vec<[f64; 2]>,
    /// Body-frame normal of body particles.
    pub wall_local_normal: Vec<[f64; 2]>,
    /// Mass of every particle (kg per unit width): ρ0 dx².
    pub mass: f64,
    pub rho0: f64,
}

impl Particles {
    pub fn n(&self) -> usize {
        self.pos.len()
    }
    pub fn nw(&self) -> usize {
        self.pos.len() - self.nf
    }
    /// Volume ρ0-based: V = m / ρ0 = dx².
    pub fn volume(&self) -> f64 {
        self.mass / self.rho0
    }
    pub fn count_flag(&self, f: SurfaceFlag) -> usize {
        self.flag.iter().filter(|&&x| x == f).count()
    }

    /// Reorders the fluid particles by `perm` (new index k takes old index `perm[k]`), to keep
    /// neighbours close in memory.
    pub fn permute_fluid(
        &mut self,
        perm: &[u32],
        scratch2: &mut Vec<[f64; 2]>,
        scratch1: &mut Vec<f64>,
        scratch_f: &mut Vec<SurfaceFlag>,
    ) {
        let nf = self.nf;
        fn apply2(v: &mut [[f64; 2]], perm: &[u32], s: &mut Vec<[f64; 2]>) {
            s.clear();
            s.extend(perm.iter().map(|&i| v[i as usize]));
            v[..perm.len()].copy_from_slice(s);
        }
        fn apply1(v: &mut [f64], perm: &[u32], s: &mut Vec<f64>) {
            s.clear();
            s.extend(perm.iter().map(|&i| v[i as usize]));
            v[..perm.len()].copy_from_slice(s);
        }
        debug_assert_eq!(perm.len(), nf);
        apply2(&mut self.pos[..nf], perm, scratch2);
        apply2(&mut self.vel[..nf], perm, scratch2);
        apply2(&mut self.acc, perm, scratch2);
        apply1(&mut self.p, perm, scratch1);
        apply1(&mut self.rho, perm, scratch1);
        scratch_f.clear();
        scratch_f.extend(perm.iter().map(|&i| self.flag[i as usize]));
        self.flag.copy_from_slice(scratch_f);
    }
}
