//! ORB-SLAM's octree distribution (`DistributeOctTree`): a level's corners are split into
//! quadrants until there are about as many cells as the level's budget, and each cell
//! keeps its strongest corner, so that the keypoints spread over the image instead of
//! crowding on its brightest echo. The splitting order decides which cells exist, so it is
//! kornia's exactly (node list, removal by `swap_remove`, stable sort in the last round).

/// A corner FAST found: its position on the level and its FAST score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Candidate {
    pub row: usize,
    pub col: usize,
    pub response: f32,
}

/// A cell `[x0, x1) x [y0, y1)` and the corners (indices) inside it.
#[derive(Debug, Clone)]
struct Node {
    x: [i32; 2],
    y: [i32; 2],
    keys: Vec<usize>,
    /// A cell with one corner is final.
    done: bool,
}

impl Node {
    fn new(x: [i32; 2], y: [i32; 2]) -> Node {
        Node {
            x,
            y,
            keys: Vec::new(),
            done: false,
        }
    }

    fn expandable(&self) -> bool {
        !self.done && self.keys.len() > 1
    }

    /// The four quadrants (top left, top right, bottom left, bottom right), split at
    /// the ceiling of half the sides; a corner on a split line goes right or down.
    fn divide(&self, candidates: &[Candidate]) -> [Node; 4] {
        let mid_x = self.x[0] + ((self.x[1] - self.x[0]) as f32 / 2.0).ceil() as i32;
        let mid_y = self.y[0] + ((self.y[1] - self.y[0]) as f32 / 2.0).ceil() as i32;
        let mut children = [
            Node::new([self.x[0], mid_x], [self.y[0], mid_y]),
            Node::new([mid_x, self.x[1]], [self.y[0], mid_y]),
            Node::new([self.x[0], mid_x], [mid_y, self.y[1]]),
            Node::new([mid_x, self.x[1]], [mid_y, self.y[1]]),
        ];
        for &key in &self.keys {
            let (x, y) = (candidates[key].col as i32, candidates[key].row as i32);
            let quadrant = usize::from(x >= mid_x) + 2 * usize::from(y >= mid_y);
            children[quadrant].keys.push(key);
        }
        children
    }
}

/// Splits every node at `indices` (in that order) and replaces them by their non-empty
/// children, appended at the end; returns the new indices of the children that can still
/// be split. `stop` is asked after each split whether to split no more.
fn split(
    nodes: &mut Vec<Node>,
    candidates: &[Candidate],
    indices: &[usize],
    mut stop: impl FnMut(usize, usize) -> bool,
) -> Vec<usize> {
    let mut children = Vec::new();
    let mut expandable = Vec::new();
    let mut removed = Vec::new();
    for &index in indices {
        for mut child in nodes[index].divide(candidates) {
            if child.keys.is_empty() {
                continue;
            }
            child.done = child.keys.len() == 1;
            if child.expandable() {
                expandable.push(children.len());
            }
            children.push(child);
        }
        removed.push(index);
        if stop(removed.len(), children.len()) {
            break;
        }
    }
    removed.sort_unstable_by(|a, b| b.cmp(a));
    for index in removed {
        nodes.swap_remove(index);
    }
    let base = nodes.len();
    nodes.extend(children);
    expandable.into_iter().map(|offset| base + offset).collect()
}

/// About `wanted` corners spread over `[x0, x1) x [y0, y1)`: the strongest of each octree
/// cell, the first of equals (one pass that splits every cell can overshoot `wanted`, as
/// in ORB-SLAM).
pub(super) fn distribute(
    candidates: &[Candidate],
    x: [i32; 2],
    y: [i32; 2],
    wanted: usize,
) -> Vec<Candidate> {
    if candidates.is_empty() || wanted == 0 {
        return Vec::new();
    }
    // First cells: as many side by side as the area is wider than high.
    let width = (x[1] - x[0]).max(1) as f32;
    let height = (y[1] - y[0]).max(1) as f32;
    let columns = ((width / height).round() as usize).max(1);
    let column_width = width / columns as f32;
    let mut nodes: Vec<Node> = (0..columns)
        .map(|i| {
            let left = x[0] + (column_width * i as f32) as i32;
            let right = x[0] + (column_width * (i + 1) as f32) as i32;
            Node::new([left, right], y)
        })
        .collect();
    for (key, candidate) in candidates.iter().enumerate() {
        let column = ((candidate.col as f32 - x[0] as f32) / column_width) as usize;
        nodes[column.min(columns - 1)].keys.push(key);
    }
    nodes.retain(|node| !node.keys.is_empty());
    for node in nodes.iter_mut() {
        node.done = node.keys.len() == 1;
    }

    while nodes.len() < wanted {
        let before = nodes.len();
        // Every splittable cell at once.
        let splittable: Vec<usize> = (0..nodes.len())
            .filter(|&i| nodes[i].expandable())
            .collect();
        if splittable.is_empty() {
            break;
        }
        let mut fresh = split(&mut nodes, candidates, &splittable, |_, _| false);
        if nodes.len() >= wanted || nodes.len() == before {
            break;
        }
        // Near the budget: split the fresh cells one at a time, those with the most
        // corners first, until the budget is met or nothing splits.
        if before + splittable.len() * 3 > wanted {
            loop {
                let round_before = nodes.len();
                if fresh.is_empty() {
                    break;
                }
                let mut by_size: Vec<(usize, usize)> =
                    fresh.iter().map(|&i| (i, nodes[i].keys.len())).collect();
                by_size.sort_by_key(|&(_, size)| size);
                let order: Vec<usize> = by_size.iter().rev().map(|&(i, _)| i).collect();
                let count = nodes.len();
                fresh = split(&mut nodes, candidates, &order, |removed, added| {
                    count - removed + added >= wanted
                });
                if nodes.len() >= wanted || nodes.len() == round_before {
                    break;
                }
            }
            break;
        }
    }

    nodes
        .iter()
        .map(|node| {
            let mut best = node.keys[0];
            for &key in &node.keys[1..] {
                if candidates[key].response > candidates[best].response {
                    best = key;
                }
            }
            candidates[best]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(row: usize, col: usize, response: f32) -> Candidate {
        Candidate { row, col, response }
    }

    #[test]
    fn one_corner_a_cell_until_the_budget() {
        // Area [0, 8) x [0, 8): one first cell; four corners, one in each quadrant of the
        // split at (4, 4), and a weaker one beside the strongest.
        let corners = [
            at(1, 1, 0.5),
            at(1, 6, 0.2),
            at(6, 1, 0.3),
            at(6, 6, 0.4),
            at(1, 2, 0.1),
        ];
        let kept = distribute(&corners, [0, 8], [0, 8], 4);
        // The first cell splits into its four quadrants: four cells, the budget.
        let mut kept: Vec<(usize, usize)> = kept.iter().map(|c| (c.row, c.col)).collect();
        kept.sort_unstable();
        assert_eq!(kept, vec![(1, 1), (1, 6), (6, 1), (6, 6)]);
    }

    #[test]
    fn a_budget_of_one_keeps_the_strongest_and_none_keeps_none() {
        let corners = [at(3, 3, 0.1), at(5, 5, 0.9), at(2, 6, 0.9)];
        let kept = distribute(&corners, [0, 8], [0, 8], 1);
        // One cell already meets the budget; of the two at 0.9 the first is kept.
        assert_eq!(kept, vec![at(5, 5, 0.9)]);
        assert!(distribute(&corners, [0, 8], [0, 8], 0).is_empty());
        assert!(distribute(&[], [0, 8], [0, 8], 5).is_empty());
    }

    #[test]
    fn a_wide_area_starts_with_side_by_side_cells() {
        // 16 wide, 8 high: two first cells [0, 8) and [8, 16); a budget of two is met
        // by them, each keeping its strongest corner.
        let corners = [at(2, 2, 0.3), at(3, 4, 0.6), at(2, 10, 0.2), at(5, 12, 0.1)];
        let kept = distribute(&corners, [0, 16], [0, 8], 2);
        assert_eq!(kept, vec![at(3, 4, 0.6), at(2, 10, 0.2)]);
    }
}
