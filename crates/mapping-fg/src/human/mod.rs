//! Non-rigid humans (§IV-A, eq. 4–8): Gaussians bound to a body model fitted to each person's
//! depth, deformed by the network D and refined photometrically over two views.
//!
//! - [`HumanMap`]: one person. Birth fits the body ([`smpl::fit`]) to the person's depth
//!   points, places Gaussians on its facets ([`smpl::gaussians_on_facets`]) and optimises
//!   their colour, opacity and scale on the person's window (eq. 4). Every later frame fits
//!   the body again from the last state, skins the Gaussians onto it, adds the network's Δμ,
//!   ΔR ([`DeformationMlp`], eq. 6–7, a residual on top of skinning) and runs eq. 8 over the
//!   views t+1 and t with the root rotation and translation as variables.
//! - [`Humans`]: a run's humans, keyed by the person instances' ids.
//!
//! Scale: the body is fitted to metric depth, so the real-scale rule of §IV-A1 (which fixes
//! the scale of a monocular regressor's mesh, `smpl::scale`) has nothing to rescale; the
//! person's size is the fitted shape β instead.

mod config;
mod geometry;
mod humans;
mod map;
mod mlp;

pub use config::HumanConfig;
pub use humans::{HumanUpdate, Humans};
pub use map::{HumanMap, HumanState, PersonView};
pub use mlp::{DeformationMlp, Encoding, MlpConfig, OUTPUTS, POSE_FEATURES};
