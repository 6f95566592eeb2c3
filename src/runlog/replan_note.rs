//! The one `/brule/replan` note that post-run analysis reads back: the executor's switch to a
//! new plan. Writer (the execution stage) and reader (the analysis) share this file, so the
//! note's wording cannot drift between them.

/// The `/brule/replan` note of a switch to a new plan, stamped at the control tick the executor
/// switched: `replan 2 adopted: nodes [20, 3, 21]; the robot turns toward node 3`. Post-run
/// analysis reads the switch back with [`parse_adopted_note`] (the plan itself is on
/// `/brule/plan`, stamped with the estimate it was made from), so the two live side by side.
pub fn adopted_note(replan: u64, node_ids: &[usize], how: &str) -> String {
    format!("replan {replan} adopted: nodes {node_ids:?}; the robot {how}")
}

/// The node ids of an [`adopted_note`]; `None` for any other `/brule/replan` note (asked,
/// made, failed, unchanged, not followed).
pub fn parse_adopted_note(note: &str) -> Option<Vec<usize>> {
    let rest = note.strip_prefix("replan ")?;
    let (number, rest) = rest.split_once(' ')?;
    number.parse::<u64>().ok()?;
    let list = rest.strip_prefix("adopted: nodes [")?;
    let (list, _) = list.split_once(']')?;
    if list.trim().is_empty() {
        return Some(Vec::new());
    }
    list.split(',').map(|n| n.trim().parse().ok()).collect()
}
