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
    /// frame's time, [`IkStatus`](super::IkStatus) updated from the pose shown. A body's
    /// joints are written here (the chains below them read them), and its runs' ends sent.
    Frame,
    /// In `PostUpdate`, after [`IkSystems::Frame`] and before `TransformSystems::Propagate`:
    /// the lone chains' joints written in one pass, each [`IkJoint`](super::IkJoint)'s angle
    /// and its `Transform` turned to it over the animated pose by the chain's
    /// [`IkWeight`](super::IkWeight); [`IkRunEnded`](super::IkRunEnded) sent. After it, every
    /// joint shows the frame's pose.
    Display,
}
