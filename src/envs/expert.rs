//! Scripted expert for the hammer task: Meta-World's `SawyerHammerV3Policy`
//! (SPEC §3), a P-controller on the hand position plus a grip rule.
//! Actions are not clipped (as in the course demos); the env clips.

/// Grasp point on the hammer handle relative to the hammer body.
const PUCK_OFFSET: [f64; 3] = [-0.04, 0.0, -0.01];
/// Where the hand drives the hammer head into the nail.
const G: [f64; 3] = [0.05, 0.71, 0.16];

pub fn expert_action(obs: &[f32; 39]) -> [f32; 4] {
    let hand = [obs[0] as f64, obs[1] as f64, obs[2] as f64];
    let puck = [
        obs[4] as f64 + PUCK_OFFSET[0],
        obs[5] as f64 + PUCK_OFFSET[1],
        obs[6] as f64 + PUCK_OFFSET[2],
    ];
    let xy = ((hand[0] - puck[0]).powi(2) + (hand[1] - puck[1]).powi(2)).sqrt();
    let dz = (hand[2] - puck[2]).abs();
    let desired = if xy > 0.04 {
        [puck[0], puck[1], puck[2] + 0.1]
    } else if dz > 0.05 && puck[2] < 0.03 {
        [puck[0], puck[1], puck[2] + 0.03]
    } else if ((hand[0] - G[0]).powi(2) + (hand[2] - G[2]).powi(2)).sqrt() > 0.02 {
        [G[0], hand[1], G[2]]
    } else {
        G
    };
    let grip = if xy > 0.04 || dz > 0.1 { 0.0 } else { 0.8 };
    [
        (10.0 * (desired[0] - hand[0])) as f32,
        (10.0 * (desired[1] - hand[1])) as f32,
        (10.0 * (desired[2] - hand[2])) as f32,
        grip,
    ]
}
