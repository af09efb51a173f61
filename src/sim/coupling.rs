//! The Rapier side of the fluid–body seam: places body particles at the body pose and hands
//! the fluid's loads to Rapier.

use crate::bodies::{Bodies, FluidLoad};
use crate::isph::{BodyLoad, Coupling};
use crate::particles::{Owner, Particles};
use crate::scene::geometry::SolidGeometry;

pub struct RapierCoupling {
    pub bodies: Bodies,
    substeps: usize,
    /// Body particle indices (into the combined arrays) and their body.
    members: Vec<(u32, u32)>,
    loads: Vec<FluidLoad>,
    /// The block's shape at t = 0 and at its current pose.
    shape0: SolidGeometry,
    shape: SolidGeometry,
    c0: [f64; 2],
}

impl RapierCoupling {
    /// Converts the body particles' positions to body-frame coordinates (origin at the
    /// centre of mass at t = 0, axes as the world's).
    pub fn new(bodies: Bodies, parts: &mut Particles, substeps: usize, shape0: SolidGeometry) -> Self {
        let nf = parts.nf;
        let mut members = vec![];
        for w in 0..parts.nw() {
            if let Owner::Body(k) = parts.wall_owner[w] {
                let (t, _) = bodies.pose(k as usize);
                let p = parts.pos[nf + w];
                parts.wall_local[w] = [p[0] - t[0], p[1] - t[1]];
                members.push(((nf + w) as u32, k));
            }
        }
        let n = bodies.len();
        let shape = shape0.clone();
        let (c0, _) = bodies.pose(0);
        RapierCoupling { bodies, substeps, members, loads: vec![FluidLoad::default(); n], shape0, shape, c0 }
    }

    /// Puts the bodies back to a checkpoint's state (`Bodies::snapshot`).
    pub(crate) fn restore(&mut self, bytes: &[u8]) -> Result<(), crate::bodies::BodyError> {
        self.bodies.restore(bytes)?;
        self.place_shape();
        Ok(())
    }

    /// Moves the block's shape to its current pose.
    fn place_shape(&mut self) {
        let (t, angle) = self.bodies.pose(0);
        let (s, c) = angle.sin_cos();
        let c0 = self.c0;
        let tr = |p: [f64; 2]| {
            let l = [p[0] - c0[0], p[1] - c0[1]];
            [c * l[0] - s * l[1] + t[0], s * l[0] + c * l[1] + t[1]]
        };
        let rot = |n: [f64; 2]| [c * n[0] - s * n[1], s * n[0] + c * n[1]];
        for (dst, src) in self.shape.parts.iter_mut().zip(&self.shape0.parts) {
            for (d, p) in dst.iter_mut().zip(src) {
                *d = tr(*p);
            }
        }
        for (dst, src) in self.shape.edges.iter_mut().zip(&self.shape0.edges) {
            dst.a = tr(src.a);
            dst.b = tr(src.b);
            dst.n = rot(src.n);
        }
    }
}

impl Coupling for RapierCoupling {
    fn bodies(&self) -> usize {
        self.bodies.len()
    }

    fn update_boundaries(&self, parts: &mut Particles) {
        let nf = parts.nf;
        for &(j, k) in &self.members {
            let (j, k) = (j as usize, k as usize);
            let w = j - nf;
            let (p, v, a) = self.bodies.point_kinematics(k, parts.wall_local[w]);
            let (_, angle) = self.bodies.pose(k);
            let (s, c) = angle.sin_cos();
            let n = parts.wall_local_normal[w];
            parts.pos[j] = p;
            parts.vel[j] = v;
            parts.wall_acc[w] = a;
            parts.wall_normal[w] = [c * n[0] - s * n[1], s * n[0] + c * n[1]];
        }
    }

    fn centre(&self, k: usize) -> [f64; 2] {
        self.bodies.state(k).com
    }

    fn max_speed(&self) -> f64 {
        (0..self.bodies.len()).map(|k| self.bodies.max_point_speed(k)).fold(0.0, f64::max)
    }

    fn transmit_forces(&mut self, t: f64, dt: f64, loads: &[BodyLoad]) -> Result<(), String> {
        for (o, l) in self.loads.iter_mut().zip(loads) {
            *o = FluidLoad { pressure: l.pressure, viscous: l.viscous, torque: l.torque };
        }
        self.bodies.step(t, dt, self.substeps, &self.loads).map_err(|e| e.to_string())?;
        self.place_shape();
        Ok(())
    }

    fn acceleration(&self, k: usize) -> [f64; 3] {
        let s = self.bodies.state(k);
        [s.acc[0], s.acc[1], s.alpha]
    }

    fn rotation_locked(&self, k: usize) -> bool {
        self.bodies.rotation_locked(k)
    }

    fn step_implicit(
        &mut self,
        t: f64,
        dt: f64,
        f1: &[BodyLoad],
        k: &[f64],
        a_prev: &[[f64; 3]],
        tol: f64,
        max_iter: usize,
    ) -> Result<(usize, bool), String> {
        for (o, l) in self.loads.iter_mut().zip(f1) {
            *o = FluidLoad { pressure: l.pressure, viscous: l.viscous, torque: l.torque };
        }
        let r = self
            .bodies
            .step_implicit(t, dt, self.substeps, &self.loads, k, a_prev, tol, max_iter)
            .map_err(|e| e.to_string())?;
        self.place_shape();
        Ok((r.iterations, r.converged))
    }

    fn geometry(&self, _: usize) -> &SolidGeometry {
        &self.shape
    }

    fn velocity(&self, k: usize) -> [f64; 2] {
        self.bodies.state(k).vel
    }

    fn angular_velocity(&self, k: usize) -> f64 {
        self.bodies.state(k).omega
    }

    fn energy(&self) -> [f64; 2] {
        (0..self.bodies.len()).map(|k| self.bodies.energy(k)).fold([0.0, 0.0], |a, e| [a[0] + e[0], a[1] + e[1]])
    }
}
