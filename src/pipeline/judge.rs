//! Stage 5 for one scene: what its executed grasps add up to, physically and by the rectangle
//! metric, under one rule for both (the paper's multigrasp count): the scene succeeds when any of
//! its K executed grasps succeeds.

use serde::{Deserialize, Serialize};

use super::Executed;
use crate::grasp::{rectangle_score, Grasp, RectScore};
use crate::trial::Reason;

/// An executed grasp whose simulation faulted: that grasp failed, and the report names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultedGrasp {
    pub rank: usize,
    pub reason: Reason,
}

/// The verdict on one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Any executed grasp held, in a scene that had come to rest.
    pub success: bool,
    /// Why the scene itself cannot be trusted (it never came to rest); it then never succeeds.
    pub fault: Option<String>,
    /// Executed grasps that ended in a simulation fault (each counts as that grasp failing).
    pub faulted: Vec<FaultedGrasp>,
    /// The rectangle metric over the same K rectangles: the best of them (a passing one of
    /// highest IoU if any passes, else the one of highest IoU); with no detection, a pass-less
    /// score; `None` without ground truth (physical success only).
    pub rectangle: Option<RectScore>,
}

/// Judges a scene from its executed grasps and the ground-truth positives (`None`: the suite
/// has no ground truth, and only physics judges). `scene_fault` is a reason the scene cannot be
/// trusted before any grasp (see [`super::Prepared::not_at_rest`]).
pub fn judge(
    scene_fault: Option<String>,
    executed: &[Executed],
    positives: Option<&[Grasp]>,
) -> Verdict {
    let faulted: Vec<FaultedGrasp> = executed
        .iter()
        .filter(|e| e.outcome.reason.is_fault())
        .map(|e| FaultedGrasp {
            rank: e.rank,
            reason: e.outcome.reason,
        })
        .collect();
    let held = executed
        .iter()
        .any(|e| e.outcome.success && !e.outcome.reason.is_fault());
    let rectangle = positives.map(|positives| {
        executed
            .iter()
            .map(|e| rectangle_score(&e.grasp, positives))
            .max_by(|a, b| {
                (a.pass, a.max_iou)
                    .partial_cmp(&(b.pass, b.max_iou))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or_else(|| rectangle_score(&Grasp::new(0.0, 0.0, 0.0, 1.0, 1.0), &[]))
    });
    Verdict {
        success: scene_fault.is_none() && held,
        fault: scene_fault,
        faulted,
        rectangle,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::Outcome;

    fn executed(rank: usize, reason: Reason, x: f32) -> Executed {
        let outcome = Outcome::ended(reason);
        Executed {
            rank,
            grasp: Grasp::new(x, 50.0, 0.0, 20.0, 40.0),
            outcome,
            robustness: None,
        }
    }

    #[test]
    fn a_faulted_grasp_among_k_is_that_grasp_failing_not_the_scene() {
        let v = judge(
            None,
            &[
                executed(0, Reason::Penetration, 10.0),
                executed(1, Reason::Held, 50.0),
            ],
            Some(&[]),
        );
        assert!(v.success, "the second grasp held");
        assert_eq!(v.faulted.len(), 1);
        assert_eq!(v.faulted[0].rank, 0);
        assert_eq!(v.fault, None);
    }

    #[test]
    fn multigrasp_success_never_falls_below_top_1() {
        let all = [
            Reason::Held,
            Reason::Slipped,
            Reason::Unstable,
            Reason::Penetration,
            Reason::Empty,
        ];
        for a in all {
            for b in all {
                for c in all {
                    let k3 = [
                        executed(0, a, 10.0),
                        executed(1, b, 50.0),
                        executed(2, c, 90.0),
                    ];
                    let top1 = judge(None, &k3[..1], None).success;
                    let top3 = judge(None, &k3, None).success;
                    assert!(top3 >= top1, "{a:?} {b:?} {c:?}");
                }
            }
        }
    }

    #[test]
    fn a_scene_that_never_came_to_rest_never_succeeds() {
        let v = judge(
            Some("still moving".into()),
            &[executed(0, Reason::Held, 10.0)],
            None,
        );
        assert!(!v.success);
        assert_eq!(v.rectangle, None, "no ground truth, no rectangle verdict");
        assert!(v.fault.is_some());
    }

    #[test]
    fn the_rectangle_metric_counts_any_of_the_k() {
        let truth = [Grasp::new(90.0, 50.0, 0.0, 20.0, 40.0)];
        let k = [
            executed(0, Reason::Slipped, 10.0),
            executed(1, Reason::Slipped, 90.0),
        ];
        assert!(!judge(None, &k[..1], Some(&truth)).rectangle.unwrap().pass);
        assert!(judge(None, &k, Some(&truth)).rectangle.unwrap().pass);
    }
}
