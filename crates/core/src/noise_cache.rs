//! [`NoiseCache`]: the scenario noise a worker keeps between batches, within a byte
//! budget, from the second pass over a scenario set on.

use crate::scenario::{ScenarioNoise, ScenarioSet};

/// Keeps the noise of the scenarios a worker computed, for the batches that come
/// back to them, as long as it fits a byte budget.
///
/// Every candidate of every batch replays the same scenarios, so drawing their
/// numbers once per run rather than once per batch saves the generator's work; the
/// budget bounds the memory this takes. Noise is kept only from the second pass over
/// a scenario set on: a run of one batch (`eval`) never pays for memory it cannot
/// reuse. The first scenarios of the worker's pass are kept, up to the budget; the
/// rest are drawn once per batch and shared by the batch's candidates. Schedulers
/// give a worker the same pieces batch after batch where they can, so what it keeps
/// is what it needs.
#[derive(Debug, Default)]
pub struct NoiseCache {
    budget: usize,
    held: Option<Held>,
}

/// What a cache holds for its current scenario set.
#[derive(Debug)]
struct Held {
    set: ScenarioSet,
    /// What one kept scenario takes at most ([`ScenarioNoise::footprint`]).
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
        NoiseCache { budget, held: None }
    }

    /// Scenario `index`'s kept noise, if there is any, for a rollout to use and give
    /// back with [`NoiseCache::keep`]. `bytes` is the task's
    /// [`ScenarioNoise::footprint`].
    pub(crate) fn take(
        &mut self,
        set: &ScenarioSet,
        index: usize,
        bytes: usize,
    ) -> Option<ScenarioNoise> {
        if bytes > self.budget {
            return None;
        }
        let held = match &mut self.held {
            Some(held) if held.set == *set && held.bytes == bytes => held,
            _ => {
                self.held = Some(Held::new(*set, bytes, index));
                return None;
            }
        };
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
        let Some(held) = self.held.as_mut().filter(|held| held.set == *set) else {
            return;
        };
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
        if held.held_bytes + grown + held.bytes > self.budget {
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
        self.held.as_ref().map_or(0, |held| {
            let kept = held.slots.iter().map(|slot| match slot {
                Slot::Kept(noise) => noise.bytes(),
                Slot::Empty | Slot::Out => 0,
            });
            kept.sum()
        })
    }
}

impl Held {
    fn new(set: ScenarioSet, bytes: usize, first: usize) -> Held {
        Held {
            set,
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

    fn footprint() -> usize {
        ScenarioNoise::footprint(Draws::uniforms(2), Draws::normals(1), Draws::NONE, HORIZON)
    }

    /// One pass over the scenarios of `set`, as a batch makes it: the indices of
    /// those the cache handed out.
    fn pass(cache: &mut NoiseCache, set: &ScenarioSet) -> Vec<usize> {
        let mut handed = Vec::new();
        for j in 0..set.count {
            let kept = cache.take(set, j, footprint());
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
        let other = ScenarioSet::heldout(1, 20);
        assert_eq!(
            pass(&mut cache, &other),
            Vec::<usize>::new(),
            "a new set starts over"
        );
        assert_eq!(cache.bytes(), 0);
    }

    #[test]
    fn a_kept_scenario_comes_back_with_its_numbers() {
        let set = ScenarioSet::training(2, 3);
        let mut cache = NoiseCache::new(1 << 20);
        for _ in 0..2 {
            pass(&mut cache, &set);
        }
        let mut kept = cache.take(&set, 1, footprint()).expect("kept");
        let mut fresh = noise(&set, 1);
        for t in [0, 50, 99] {
            assert_eq!(kept.tapes().0.step(t), fresh.tapes().0.step(t));
        }
        assert_eq!(kept.reset(), fresh.reset());
    }
}
