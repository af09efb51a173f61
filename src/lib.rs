//! slidewave: incompressible SPH (ISPH) for landslide-generated water waves, with rigid
//! blocks driven by Rapier.
//!
//! Floors, from the top down; a module uses only those below it:
//! - [`sim`]: the time loop (scene → particles and bodies → steps → probes → output);
//! - [`isph`]: the step's stages; [`bodies`]: the Rapier world;
//! - [`neighbours`], [`boundary`], [`probes`], [`output`], [`compare`], [`plot`];
//! - [`scene`], [`linsolve`], [`particles`], [`rheology`], [`kernel`].

pub mod bodies;
pub mod boundary;
pub mod compare;
pub mod isph;
pub mod kernel;
pub mod linsolve;
pub mod neighbours;
pub mod output;
pub mod particles;
pub mod plot;
pub mod probes;
pub mod rheology;
pub mod scene;
pub mod sim;
pub mod sweep;

/// Directory of the external reference data: `SLIDEWAVE_DATA`, else `../shared/data`
/// relative to the crate (the team's layout). `None` when neither exists.
pub fn data_dir() -> Option<std::path::PathBuf> {
    if let Ok(d) = std::env::var("SLIDEWAVE_DATA") {
        let p = std::path::PathBuf::from(d);
        return p.is_dir().then_some(p);
    }
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    p.is_dir().then_some(p)
}
