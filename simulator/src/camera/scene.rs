//! What the cameras see at one instant: the gates' tori (with their velocities), the walls,
//! the floor and the lighting, copied out of the [`World`] so that the renderer does not
//! depend on how the world stores them and so that sub-steps between physics steps can place
//! the gates exactly where they are at the sub-step's time.

use nalgebra::{Unit, Vector3};

pub use crate::world::Wall;
use crate::world::World;
use crate::world::geometry::Torus;

/// A gate as the renderer needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneGate {
    pub id: u32,
    pub torus: Torus,
    pub vel_ned: Vector3<f64>,
}

/// Constant lighting: one distant light plus ambient, Lambertian surfaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Unit vector pointing towards the light, NED.
    pub to_light_ned: Unit<Vector3<f64>>,
    /// Ambient fraction of the illumination (0..1).
    pub ambient: f64,
    /// Directional fraction of the illumination.
    pub diffuse: f64,
    /// Intensity seen where a ray hits nothing (background far away), linear.
    pub sky_intensity: f64,
    /// Albedo of the gates' tube (bright, so the ring stands out from the textured scene).
    pub gate_albedo: f64,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            // From above, a little from the south-west: tubes get a visible shading gradient.
            to_light_ned: Unit::new_normalize(Vector3::new(-0.3, -0.4, -1.0)),
            ambient: 0.35,
            diffuse: 0.65,
            sky_intensity: 0.25,
            gate_albedo: 0.95,
        }
    }
}

/// The renderable scene.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    pub gates: Vec<SceneGate>,
    pub walls: Vec<Wall>,
    /// Floor plane height, NED down (0 in every world here).
    pub floor_down_m: f64,
    pub floor_texture_seed: u64,
    pub lighting: Lighting,
}

impl Scene {
    /// The scene of `world` with the gates placed where they are at `t_s`.
    pub fn from_world_at(world: &World, t_s: f64) -> Scene {
        let mut s = Scene::default();
        s.update_from_world(world, t_s);
        s
    }

    /// Refills this scene from `world` at `t_s`, reusing its storage (no allocation once
    /// the gate and wall counts are stable).
    pub fn update_from_world(&mut self, world: &World, t_s: f64) {
        self.gates.clear();
        for i in 0..world.gates().len() {
            if let Some(g) = world.gate_at(i, t_s) {
                self.gates.push(SceneGate { id: g.id, torus: g.torus(), vel_ned: g.vel_ned });
            }
        }
        if self.walls.as_slice() != world.walls() {
            self.walls.clear();
            self.walls.extend_from_slice(world.walls());
        }
        self.floor_down_m = world.floor_down_m();
        self.floor_texture_seed = world.floor_texture_seed();
    }
}
