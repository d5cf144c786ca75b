//! MakeHuman macro targets and their blending weights.
//!
//! The rule is MakeHuman 1.1's (`human.py`, `_set*Vals`), which is the one the schema's
//! [`MacroParameters`] documents: every parameter lies in `[0, 1]`, gender 0 is female and 1 male,
//! age 0.5 is 25 years and 1 is 90 years, and 0.5 is the average of muscle, weight, height and
//! proportions. Each parameter becomes weights on named variations:
//!
//! | parameter | weights |
//! |---|---|
//! | gender `g` | female `1 − g`, male `g` |
//! | age `a ≥ 0.5` | old `2a − 1`, young `1 − old` |
//! | muscle, weight `m` | max `max(0, 2m − 1)`, min `max(0, 1 − 2m)`, average `1 − max − min` |
//! | height `h` | maxheight `max(0, 2h − 1)`, minheight `max(0, 1 − 2h)` (average has no target) |
//! | proportions `p` | idealproportions `max(0, 2p − 1)`, uncommonproportions `max(0, 1 − 2p)` |
//! | race | african, asian, caucasian `1/3` each (MakeHuman's default human) |
//!
//! A target's coefficient is the product of the weights of the variations in its name. This
//! differs from Anny's rule (which the data README describes) in three ways: Anny's gender 0 is
//! male, its age anchors are spread over child/young/old, and its height 0.5 adds half of both
//! height targets. With MakeHuman's rule the all-0.5 human is MakeHuman's default human, whose
//! joints are the rig's `default_position` values.
//!
//! The model is an adult model: ages below 0.5 would need the child and baby height and
//! proportion targets, which the shipped data does not hold, and are rejected.

use same_schemas::MacroParameters;

use super::error::BodyError;

/// Gender variation of a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Gender {
    Female,
    Male,
}

/// Age variation of a target (adult ages only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Age {
    Young,
    Old,
}

/// Three-level variation of muscle and weight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Min,
    Average,
    Max,
}

/// Height variation of a height target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum HeightVariation {
    MinHeight,
    MaxHeight,
}

/// Proportion variation of a proportions target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ProportionVariation {
    Ideal,
    Uncommon,
}

/// Race variation of a race target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Race {
    African,
    Asian,
    Caucasian,
}

/// One macro target of the model, named by its variations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum TargetKey {
    /// `macrodetails/universal-{gender}-{age}-{muscle}muscle-{weight}weight`
    Universal {
        gender: Gender,
        age: Age,
        muscle: Level,
        weight: Level,
    },
    /// `macrodetails/{race}-{gender}-{age}`
    Race {
        race: Race,
        gender: Gender,
        age: Age,
    },
    /// `macrodetails/height/{gender}-{age}-{muscle}muscle-{weight}weight-{height}`
    Height {
        gender: Gender,
        age: Age,
        muscle: Level,
        weight: Level,
        height: HeightVariation,
    },
    /// `macrodetails/proportions/{gender}-{age}-{muscle}muscle-{weight}weight-{proportions}`
    Proportions {
        gender: Gender,
        age: Age,
        muscle: Level,
        weight: Level,
        proportions: ProportionVariation,
    },
}

const GENDERS: [Gender; 2] = [Gender::Female, Gender::Male];
const AGES: [Age; 2] = [Age::Young, Age::Old];
const LEVELS: [Level; 3] = [Level::Min, Level::Average, Level::Max];
const RACES: [Race; 3] = [Race::African, Race::Asian, Race::Caucasian];

impl TargetKey {
    /// Every macro target of the adult model, in a fixed order (the asset's order).
    pub fn all() -> Vec<TargetKey> {
        let mut keys = Vec::with_capacity(192);
        for gender in GENDERS {
            for age in AGES {
                for muscle in LEVELS {
                    for weight in LEVELS {
                        keys.push(TargetKey::Universal {
                            gender,
                            age,
                            muscle,
                            weight,
                        });
                    }
                }
                for race in RACES {
                    keys.push(TargetKey::Race { race, gender, age });
                }
                for muscle in LEVELS {
                    for weight in LEVELS {
                        for height in [HeightVariation::MinHeight, HeightVariation::MaxHeight] {
                            keys.push(TargetKey::Height {
                                gender,
                                age,
                                muscle,
                                weight,
                                height,
                            });
                        }
                        for proportions in
                            [ProportionVariation::Ideal, ProportionVariation::Uncommon]
                        {
                            keys.push(TargetKey::Proportions {
                                gender,
                                age,
                                muscle,
                                weight,
                                proportions,
                            });
                        }
                    }
                }
            }
        }
        keys
    }

    /// The target's path below `targets/`, without the `.target.gz` suffix.
    pub fn path(&self) -> String {
        match *self {
            TargetKey::Universal {
                gender,
                age,
                muscle,
                weight,
            } => format!(
                "macrodetails/universal-{}-{}-{}muscle-{}weight",
                gender.name(),
                age.name(),
                muscle.name(),
                weight.name()
            ),
            TargetKey::Race { race, gender, age } => {
                format!(
                    "macrodetails/{}-{}-{}",
                    race.name(),
                    gender.name(),
                    age.name()
                )
            }
            TargetKey::Height {
                gender,
                age,
                muscle,
                weight,
                height,
            } => format!(
                "macrodetails/height/{}-{}-{}muscle-{}weight-{}",
                gender.name(),
                age.name(),
                muscle.name(),
                weight.name(),
                match height {
                    HeightVariation::MinHeight => "minheight",
                    HeightVariation::MaxHeight => "maxheight",
                }
            ),
            TargetKey::Proportions {
                gender,
                age,
                muscle,
                weight,
                proportions,
            } => format!(
                "macrodetails/proportions/{}-{}-{}muscle-{}weight-{}",
                gender.name(),
                age.name(),
                muscle.name(),
                weight.name(),
                match proportions {
                    ProportionVariation::Ideal => "idealproportions",
                    ProportionVariation::Uncommon => "uncommonproportions",
                }
            ),
        }
    }

    /// The key whose [`path`](Self::path) is `path`.
    pub fn from_path(path: &str) -> Option<TargetKey> {
        TargetKey::all().into_iter().find(|k| k.path() == path)
    }

    /// The target's blending coefficient: the product of its variations' weights.
    pub fn coefficient(&self, w: &MacroWeights) -> f64 {
        match *self {
            TargetKey::Universal {
                gender,
                age,
                muscle,
                weight,
            } => w.gender(gender) * w.age(age) * w.muscle(muscle) * w.weight(weight),
            TargetKey::Race {
                race: _,
                gender,
                age,
            } => w.race * w.gender(gender) * w.age(age),
            TargetKey::Height {
                gender,
                age,
                muscle,
                weight,
                height,
            } => {
                let h = match height {
                    HeightVariation::MinHeight => w.min_height,
                    HeightVariation::MaxHeight => w.max_height,
                };
                w.gender(gender) * w.age(age) * w.muscle(muscle) * w.weight(weight) * h
            }
            TargetKey::Proportions {
                gender,
                age,
                muscle,
                weight,
                proportions,
            } => {
                let p = match proportions {
                    ProportionVariation::Ideal => w.ideal,
                    ProportionVariation::Uncommon => w.uncommon,
                };
                w.gender(gender) * w.age(age) * w.muscle(muscle) * w.weight(weight) * p
            }
        }
    }
}

impl Gender {
    fn name(self) -> &'static str {
        match self {
            Gender::Female => "female",
            Gender::Male => "male",
        }
    }
}

impl Age {
    fn name(self) -> &'static str {
        match self {
            Age::Young => "young",
            Age::Old => "old",
        }
    }
}

impl Level {
    fn name(self) -> &'static str {
        match self {
            Level::Min => "min",
            Level::Average => "average",
            Level::Max => "max",
        }
    }
}

impl Race {
    fn name(self) -> &'static str {
        match self {
            Race::African => "african",
            Race::Asian => "asian",
            Race::Caucasian => "caucasian",
        }
    }
}

/// The variation weights of one set of macro parameters (MakeHuman 1.1's rule, see the module
/// documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MacroWeights {
    male: f64,
    old: f64,
    muscle: [f64; 3],
    weight: [f64; 3],
    min_height: f64,
    max_height: f64,
    ideal: f64,
    uncommon: f64,
    race: f64,
}

/// `[min, average, max]` weights of a three-level parameter.
fn three_level(v: f64) -> [f64; 3] {
    let max = (2.0 * v - 1.0).max(0.0);
    let min = (1.0 - 2.0 * v).max(0.0);
    [min, 1.0 - max - min, max]
}

impl MacroWeights {
    /// The weights of `m`; every parameter must be finite and in `[0, 1]`, and age at least 0.5.
    pub fn new(m: &MacroParameters) -> Result<Self, BodyError> {
        let fields = [
            ("gender", m.gender),
            ("age", m.age),
            ("muscle", m.muscle),
            ("weight", m.weight),
            ("height", m.height),
            ("proportions", m.proportions),
        ];
        for (field, value) in fields {
            if !(0.0..=1.0).contains(&value) {
                return Err(BodyError::Macro {
                    field,
                    value,
                    reason: "must lie in [0, 1]",
                });
            }
        }
        if m.age < 0.5 {
            return Err(BodyError::Macro {
                field: "age",
                value: m.age,
                reason: "the adult model needs age >= 0.5 (25 years)",
            });
        }
        Ok(MacroWeights {
            male: m.gender,
            old: 2.0 * m.age - 1.0,
            muscle: three_level(m.muscle),
            weight: three_level(m.weight),
            min_height: (1.0 - 2.0 * m.height).max(0.0),
            max_height: (2.0 * m.height - 1.0).max(0.0),
            ideal: (2.0 * m.proportions - 1.0).max(0.0),
            uncommon: (1.0 - 2.0 * m.proportions).max(0.0),
            race: 1.0 / 3.0,
        })
    }

    fn gender(&self, g: Gender) -> f64 {
        match g {
            Gender::Female => 1.0 - self.male,
            Gender::Male => self.male,
        }
    }

    fn age(&self, a: Age) -> f64 {
        match a {
            Age::Young => 1.0 - self.old,
            Age::Old => self.old,
        }
    }

    fn muscle(&self, l: Level) -> f64 {
        self.muscle[l as usize]
    }

    fn weight(&self, l: Level) -> f64 {
        self.weight[l as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(
        gender: f64,
        age: f64,
        muscle: f64,
        weight: f64,
        height: f64,
        p: f64,
    ) -> MacroParameters {
        MacroParameters {
            gender,
            age,
            muscle,
            weight,
            height,
            proportions: p,
        }
    }

    #[test]
    fn all_keys_are_distinct_and_round_trip_through_their_path() {
        let keys = TargetKey::all();
        assert_eq!(keys.len(), 192);
        let paths: std::collections::BTreeSet<String> = keys.iter().map(|k| k.path()).collect();
        assert_eq!(paths.len(), 192);
        for k in &keys {
            assert_eq!(TargetKey::from_path(&k.path()), Some(*k));
        }
        assert_eq!(
            TargetKey::Height {
                gender: Gender::Male,
                age: Age::Old,
                muscle: Level::Average,
                weight: Level::Max,
                height: HeightVariation::MinHeight
            }
            .path(),
            "macrodetails/height/male-old-averagemuscle-maxweight-minheight"
        );
    }

    #[test]
    fn weights_follow_makehuman() {
        let w = MacroWeights::new(&params(0.25, 0.8, 0.75, 0.5, 0.1, 0.9)).unwrap();
        let uni = TargetKey::Universal {
            gender: Gender::Female,
            age: Age::Old,
            muscle: Level::Max,
            weight: Level::Average,
        };
        // female 0.75, old 0.6, maxmuscle 0.5, averageweight 1.
        assert!((uni.coefficient(&w) - 0.75 * 0.6 * 0.5).abs() < 1e-12);
        let h = TargetKey::Height {
            gender: Gender::Male,
            age: Age::Young,
            muscle: Level::Average,
            weight: Level::Average,
            height: HeightVariation::MinHeight,
        };
        // male 0.25, young 0.4, averagemuscle 0.5, averageweight 1, minheight 0.8.
        assert!((h.coefficient(&w) - 0.25 * 0.4 * 0.5 * 0.8).abs() < 1e-12);
        let p = TargetKey::Proportions {
            gender: Gender::Male,
            age: Age::Young,
            muscle: Level::Max,
            weight: Level::Average,
            proportions: ProportionVariation::Uncommon,
        };
        assert_eq!(p.coefficient(&w), 0.0);
    }

    #[test]
    fn universal_coefficients_sum_to_one() {
        let w = MacroWeights::new(&params(0.3, 0.7, 0.2, 0.9, 0.5, 0.5)).unwrap();
        let sum: f64 = TargetKey::all()
            .iter()
            .filter(|k| matches!(k, TargetKey::Universal { .. }))
            .map(|k| k.coefficient(&w))
            .sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }

    #[test]
    fn average_height_and_proportions_are_neutral() {
        let w = MacroWeights::new(&params(1.0, 0.5, 0.5, 0.5, 0.5, 0.5)).unwrap();
        assert!(
            TargetKey::all()
                .iter()
                .filter(|k| matches!(k, TargetKey::Height { .. } | TargetKey::Proportions { .. }))
                .all(|k| k.coefficient(&w) == 0.0)
        );
    }

    #[test]
    fn rejects_out_of_range_and_child_ages() {
        assert!(matches!(
            MacroWeights::new(&params(1.5, 0.5, 0.5, 0.5, 0.5, 0.5)),
            Err(BodyError::Macro {
                field: "gender",
                ..
            })
        ));
        assert!(matches!(
            MacroWeights::new(&params(0.5, 0.5, f64::NAN, 0.5, 0.5, 0.5)),
            Err(BodyError::Macro {
                field: "muscle",
                ..
            })
        ));
        assert!(matches!(
            MacroWeights::new(&params(0.5, 0.3, 0.5, 0.5, 0.5, 0.5)),
            Err(BodyError::Macro { field: "age", .. })
        ));
    }
}
