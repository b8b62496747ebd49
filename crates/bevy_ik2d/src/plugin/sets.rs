//! The plugin's system sets: the stages of a tick and of a frame, each one module.

use bevy::prelude::*;

/// The plugin's system sets, chained in its schedule in this order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IkSystems {
    /// Changed and new chains measured; edited joints taken; what could wake a sleeping
    /// chain found.
    Prepare,
    /// Each chain whose inputs changed read (its target, settings and edits; a new run
    /// started), then its iterations run: chains in parallel, each in one pass, and the
    /// bodies. The last of the tick's IK: a game system that reads the solver's work of
    /// this tick goes after it. (What is shown is the frame's: [`IkSystems::Frame`].)
    Solve,
    /// In `PostUpdate`, after `AnimationSystems`: each awake chain brought to its goals as
    /// they stand in this frame, its shown pose followed under the speed limits in the
    /// frame's time, the angles written to the [`IkJoint`](super::IkJoint)s, [`IkStatus`](super::IkStatus) updated from the
    /// pose shown, [`IkRunEnded`](super::IkRunEnded) sent.
    Frame,
    /// In `PostUpdate`, after [`IkSystems::Frame`] and before `TransformSystems::Propagate`:
    /// the joints' `Transform`s turned to their shown angles, over the animated pose by each
    /// chain's [`IkWeight`](super::IkWeight).
    Display,
}
