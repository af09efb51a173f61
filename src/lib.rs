//! slidewave: incompressible SPH (ISPH) for landslide-generated water waves, with rigid
//! blocks driven by Rapier.
//!
//! Floors, from the top down; a module uses only those below it:
//! - [`sim`]: the time loop (scene → particles and bodies → steps → probes → output);
//! - [`isph`]: the step's stages; [`bodies`]: the Rapier world;
//! - [`neighbours`], [`boundary`], [`gap_fill`], [`probes`], [`output`], [`compare`], [`plot`];
//! - [`scene`], [`linsolve`], [`particles`], [`rheology`], [`kernel`].

pub mod bodies;
pub mod boundary;
pub mod compare;
pub mod gap_fill;
pub mod isph;
pub mod kernel;
pub mod linsolve;
pub mod neighbours;
pub mod output;
pub mod particles;
pub mod plot;
pub mod probes;
pub mod reference;
pub mod rheology;
pub mod scene;
pub mod sim;
pub mod sweep;

/// Directory of the measured reference data (`dam_break/…`): `SLIDEWAVE_DATA` when set (an
/// explicit override, which must exist), else the repository's own `data/`, which ships the
/// measured series. `None` when the chosen directory lacks `dam_break/`.
pub fn data_dir() -> Option<std::path::PathBuf> {
    let p = match std::env::var_os("SLIDEWAVE_DATA") {
        Some(d) => std::path::PathBuf::from(d),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data"),
    };
    p.join("dam_break").is_dir().then_some(p)
}
