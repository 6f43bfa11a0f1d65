//! [`NoiseCache`]: the scenario noise a worker keeps between batches, within a byte
//! budget, from the second pass over a scenario set on.

use crate::scenario::{NoiseShape, ScenarioNoise, ScenarioSet};

/// Scenario sets held at once: a run's training set and the held-out set it checks
/// its best policy on, so that a check does not throw the training noise away.
const SETS_HELD: usize = 2;

/// Keeps the noise of the scenarios a worker computed, for the batches that come
/// back to them, as long as it fits a byte budget.
///
/// Every candidate of every batch replays the same scenarios, so drawing their
/// numbers once per run rather than once per batch saves the generator's work; the
/// budget bounds the memory this takes. A first pass over a set keeps nothing, so a
/// run of one batch (`eval`) pays for no memory it cannot reuse; the second pass
/// keeps what fits, the first scenarios it meets, and the third and later passes
/// replay them. A pass starts again when a scenario at or before the last one asked
/// for is asked for: work stealing, which hands a thread earlier scenarios within a
/// batch, can start it early, within the budget all the same. Schedulers give a
/// worker the same pieces batch after batch where they can, so what it keeps is what
/// it needs.
#[derive(Debug, Default)]
pub struct NoiseCache {
    budget: usize,
    /// The sets held, the most recently used last.
    held: Vec<Held>,
}

/// What a cache holds for one scenario set.
#[derive(Debug)]
struct Held {
    set: ScenarioSet,
    /// The draws of the task whose noise this is: noise of another task is not kept.
    shape: NoiseShape,
    /// What one kept scenario takes at most ([`NoiseShape::footprint`]).
    bytes: usize,
    /// The first scenario of the first pass: slot `k` is scenario `first + k`.
    first: usize,
    /// The last scenario asked for: asking again for it or an earlier one starts a
    /// new pass.
    last: usize,
    /// Whether a pass over the set has started again: only then is noise kept.
    repeated: bool,
    slots: Vec<Slot>,
    /// Bytes the slots stand for: their table, and each kept scenario's footprint.
    held_bytes: usize,
}

#[derive(Debug)]
enum Slot {
    /// Nothing kept, nothing counted.
    Empty,
    /// Counted in the budget, and handed out to a rollout until it comes back.
    Out,
    Kept(Box<ScenarioNoise>),
}

impl NoiseCache {
    /// A cache that keeps at most `budget` bytes of noise (0 keeps nothing).
    pub fn new(budget: usize) -> NoiseCache {
        NoiseCache {
            budget,
            held: Vec::new(),
        }
    }

    /// Scenario `index`'s kept noise, if there is any, for a rollout of a task whose
    /// noise has `shape` to use and give back with [`NoiseCache::keep`].
    pub(crate) fn take(
        &mut self,
        set: &ScenarioSet,
        index: usize,
        shape: NoiseShape,
    ) -> Option<ScenarioNoise> {
        let bytes = shape.footprint();
        if bytes > self.budget {
            return None;
        }
        let Some(at) = self.position(set, shape) else {
            if self.held.len() == SETS_HELD {
                self.held.remove(0);
            }
            self.held.push(Held::new(*set, shape, bytes, index));
            return None;
        };
        // The most recently used set goes last: a third set replaces the other one.
        let last = self.held.len() - 1;
        self.held.swap(at, last);
        let held = &mut self.held[last];
        if index <= held.last {
            held.repeated = true;
        }
        held.last = index;
        let slot = held.slots.get_mut(index.checked_sub(held.first)?)?;
        match std::mem::replace(slot, Slot::Out) {
            Slot::Kept(noise) => Some(*noise),
            Slot::Out => None,
            Slot::Empty => {
                *slot = Slot::Empty;
                None
            }
        }
    }

    /// Gives scenario `index`'s noise back after its rollouts: it is kept if its slot
    /// was kept before, or if this is a repeated pass and it fits the budget.
    pub(crate) fn keep(&mut self, set: &ScenarioSet, index: usize, noise: ScenarioNoise) {
        let Some(at) = self.position(set, noise.shape()) else {
            return;
        };
        let others: usize = (self.held.iter().enumerate())
            .filter(|&(i, _)| i != at)
            .map(|(_, held)| held.held_bytes)
            .sum();
        let held = &mut self.held[at];
        let Some(k) = index.checked_sub(held.first) else {
            return;
        };
        if let Some(slot @ Slot::Out) = held.slots.get_mut(k) {
            *slot = Slot::Kept(Box::new(noise));
            return;
        }
        if !held.repeated {
            return;
        }
        // The slots up to `k` are a table, counted too: twice their size, as a growing
        // vector holds up to twice what it uses.
        let grown = (k + 1).saturating_sub(held.slots.len()) * 2 * size_of::<Slot>();
        let needed = (others.saturating_add(held.held_bytes))
            .saturating_add(grown)
            .saturating_add(held.bytes);
        if needed > self.budget {
            return;
        }
        if k >= held.slots.len() {
            held.slots.resize_with(k + 1, || Slot::Empty);
            held.held_bytes += grown;
        }
        if matches!(held.slots[k], Slot::Empty) {
            held.held_bytes += held.bytes;
            held.slots[k] = Slot::Kept(Box::new(noise));
        }
    }

    /// Bytes of noise currently held.
    pub fn bytes(&self) -> usize {
        let kept = self.held.iter().flat_map(|held| &held.slots);
        kept.map(|slot| match slot {
            Slot::Kept(noise) => noise.bytes(),
            Slot::Empty | Slot::Out => 0,
        })
        .sum()
    }

    /// Where the noise of `set` for tasks of `shape` is held.
    fn position(&self, set: &ScenarioSet, shape: NoiseShape) -> Option<usize> {
        (self.held.iter()).position(|held| held.set == *set && held.shape == shape)
    }
}

impl Held {
    fn new(set: ScenarioSet, shape: NoiseShape, bytes: usize, first: usize) -> Held {
        Held {
            set,
            shape,
            bytes,
            first,
            last: first,
            repeated: false,
            slots: Vec::new(),
            held_bytes: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Draws;

    const HORIZON: usize = 100;

    fn noise(set: &ScenarioSet, index: usize) -> ScenarioNoise {
        set.noise(
            index,
            Draws::uniforms(2),
            Draws::normals(1),
            Draws::NONE,
            HORIZON,
        )
    }

    const SHAPE: NoiseShape = NoiseShape {
        reset: Draws::uniforms(2),
        env_step: Draws::normals(1),
        policy_step: Draws::NONE,
        horizon: HORIZON,
    };

    fn footprint() -> usize {
        SHAPE.footprint()
    }

    /// One pass over the scenarios of `set`, as a batch makes it: the indices of
    /// those the cache handed out.
    fn pass(cache: &mut NoiseCache, set: &ScenarioSet) -> Vec<usize> {
        let mut handed = Vec::new();
        for j in 0..set.count {
            let kept = cache.take(set, j, SHAPE);
            if kept.is_some() {
                handed.push(j);
            }
            cache.keep(set, j, kept.unwrap_or_else(|| noise(set, j)));
        }
        handed
    }

    #[test]
    fn noise_is_kept_from_the_second_pass_on_and_within_the_budget() {
        let set = ScenarioSet::training(1, 20);
        // Room for the table and five scenarios.
        let budget = 20 * 2 * size_of::<Slot>() + 5 * footprint();
        let mut cache = NoiseCache::new(budget);
        assert_eq!(
            pass(&mut cache, &set),
            Vec::<usize>::new(),
            "a first pass keeps nothing"
        );
        assert_eq!(cache.bytes(), 0);
        assert_eq!(
            pass(&mut cache, &set),
            Vec::<usize>::new(),
            "the second pass keeps"
        );
        assert!(cache.bytes() > 0 && cache.bytes() <= budget);
        assert_eq!(
            pass(&mut cache, &set),
            vec![0, 1, 2, 3, 4],
            "the third hands them out"
        );
        assert_eq!(
            pass(&mut cache, &set),
            vec![0, 1, 2, 3, 4],
            "and keeps them"
        );
        // A held-out check on another set keeps the training noise.
        let heldout = ScenarioSet::heldout(1, 20);
        let none = Vec::<usize>::new();
        assert_eq!(pass(&mut cache, &heldout), none, "a new set starts over");
        assert_eq!(
            pass(&mut cache, &set),
            vec![0, 1, 2, 3, 4],
            "the first set is kept"
        );
        // A third set replaces the least recently used one.
        pass(&mut cache, &ScenarioSet::training(9, 20));
        assert_eq!(pass(&mut cache, &set), vec![0, 1, 2, 3, 4], "still kept");
        assert_eq!(pass(&mut cache, &heldout), none, "replaced");
    }

    #[test]
    fn noise_of_another_task_is_neither_kept_nor_handed_out() {
        let set = ScenarioSet::training(4, 6);
        let mut cache = NoiseCache::new(1 << 20);
        for _ in 0..2 {
            pass(&mut cache, &set);
        }
        let longer = NoiseShape {
            horizon: HORIZON + 1,
            ..SHAPE
        };
        assert!(cache.take(&set, 0, longer).is_none(), "another horizon");
        let other = set.noise(
            0,
            SHAPE.reset,
            SHAPE.env_step,
            SHAPE.policy_step,
            HORIZON + 1,
        );
        cache.keep(&set, 0, other);
        assert_eq!(pass(&mut cache, &set), vec![0, 1, 2, 3, 4, 5]);
    }

    #[test]
    fn a_kept_scenario_comes_back_with_its_numbers() {
        let set = ScenarioSet::training(2, 3);
        let mut cache = NoiseCache::new(1 << 20);
        for _ in 0..2 {
            pass(&mut cache, &set);
        }
        let mut kept = cache.take(&set, 1, SHAPE).expect("kept");
        let mut fresh = noise(&set, 1);
        for t in [0, 50, 99] {
            assert_eq!(kept.tapes().0.step(t), fresh.tapes().0.step(t));
        }
        assert_eq!(kept.reset(), fresh.reset());
    }
}
