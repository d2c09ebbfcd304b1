//! What the remote plans, as the `markers` crate draws it (`/remote/markers`):
//! pure, read from the controller's public state — the binary only stamps and
//! publishes the array ([`markers::PlanMarkers`] remembers what it drew and
//! starts an array with `DELETEALL` once the plan is gone).
//!
//! During an autonomous motion ([`Mode::Autonomous`] with a plan):
//! - **path**: the reference position `x` now, then the target `μ_{q}` of every
//!   stay still ahead in the generated sequence `q_t … q_H`
//!   ([`Plan::stays_ahead`]): the points eq. (3) tracks, in order, from where
//!   the reference is to the goal (a run of one state is one point). It is the
//!   sequence of targets, not a simulation of the limited reference between
//!   them (that would cost a control period's work per tick ahead);
//! - **current**: the state tracked now and its target;
//! - **goals**: the committed goal with its belief, or, while the goal is
//!   uncertain ([`crate::autonomy::Wait`]), the candidate goals with their
//!   posterior probabilities.
//!
//! Holding at a branch point, waiting for the goal to become certain
//! ([`RemoteController::waiting_for_goal`]), the plan that led there is drawn
//! too (its candidates are what the remote waits to decide between). In any
//! other mode there is no plan to draw: [`plan_view`] is `None`.

use baxter::JOINT_COUNT;
use markers::{ArmMap, Goal, Plan as PlanDrawing};

use crate::autonomy::Plan;
use crate::config::Settings;
use crate::controller::RemoteController;
use crate::output::Mode;

/// The remote's joints as an arm for the markers: `joint_names` are the arm's
/// joints in the order `s0 … w2` (`config`), whatever the robot calls them.
pub fn arm_map(settings: &Settings) -> ArmMap {
    let mut index = [0; JOINT_COUNT];
    for (j, i) in index.iter_mut().enumerate() {
        *i = j;
    }
    ArmMap {
        arm: settings.arm,
        index,
    }
}

/// The plan to draw now, if the controller is finishing the task alone (or
/// waits at a branch point for its goal).
pub fn plan_view(controller: &RemoteController) -> Option<PlanDrawing> {
    if controller.mode() != Mode::Autonomous && !controller.waiting_for_goal() {
        return None;
    }
    let plan = controller.plan()?;
    Some(drawing(
        plan,
        controller.reference().map(|r| r.x.as_slice()),
    ))
}

/// The drawing of `plan` with the reference position `x` now (if known).
pub fn drawing(plan: &Plan, x: Option<&[f64]>) -> PlanDrawing {
    let model = plan.model();
    let target = |state: usize| model.tracker.target(state).as_slice().to_vec();
    let mut path: Vec<Vec<f64>> = x.map(<[f64]>::to_vec).into_iter().collect();
    path.extend(plan.stays_ahead().into_iter().map(target));
    let current = plan.current_state();
    let goal = |state: usize, probability: f64| Goal {
        state,
        mean: target(state),
        name: model.model.goal_name(state).unwrap_or_default().to_string(),
        probability,
    };
    let goals = match (plan.goal(), plan.wait()) {
        (Some(g), _) => vec![goal(g.state, g.probability)],
        (None, Some(wait)) => wait
            .candidates
            .iter()
            .map(|&(state, p)| goal(state, p))
            .collect(),
        (None, None) => Vec::new(),
    };
    PlanDrawing {
        path,
        current: Some((current, target(current))),
        goals,
    }
}
