# The documentation site: `make docs` runs `mkdocs build --strict` (any warning fails).
# Every ```python block of these pages is also run by the test suite (Sybil).
site_name: decpomdp
site_description: Dec-POMDP models, the natural actor-critic of Melo (ECAI 2008), planners and evaluation
docs_dir: docs
# build/ is ignored by git; the site never lands in the working tree's tracked paths.
site_dir: build/site
strict: true
# committed result files (docs/data/): data for tests and generated tables, not pages
exclude_docs: |
  data/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - tables

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - scripts/griffe_roles.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            members_order: source
            filters: ["!^_"]
            show_root_heading: false
            show_root_toc_entry: false
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Models and files: guide/models.md
      - Bundled problems: problems.md
      - Learning and presets: guide/learning.md
      - Planning and budgets: guide/planning.md
      - The centralized bound: guide/bound.md
      - Evaluating any policy: guide/evaluation.md
      - PettingZoo environments: guide/envs.md
      - IPPO, MAPPO, QMIX (BenchMARL): guide/marl.md
      - Sweeps, local and on Ray: guide/sweeps.md
      - The benchmark suite: guide/benchmarks.md
      - "Extending: planners, suite kinds, problems": extending.md
  - Findings:
      - "Results: Table 1, the presets, the suite": results.md
      - Suite benchmark (every problem, every method): benchmarks.md
      - The learner (Table 1): learner.md
      - Fidelity study: fidelity.md
      - "Departures, pre-registered": departures.md
      - Locality of interaction: locality.md
      - "Window policies, centralized critic (ctde)": ctde.md
      - "IPPO, MAPPO, QMIX beside the planners": marl.md
      - Planners: planners.md
      - RS-MAA*, side by side: peer.md
      - MBDP: mbdp.md
      - "relay4: long horizons": relay4.md
      - The centralized bound: bound.md
      - Policies: policies.md
      - Sweeps: sweeps.md
  - Architecture: architecture.md
  - The SPEC: spec.md
  - Citing and reporting: citing.md
  - API reference:
      - Overview: api/index.md
      - decpomdp: api/decpomdp.md
      - decpomdp.beliefs:
          - decpomdp.beliefs: api/decpomdp.beliefs.md
      - decpomdp.budget: api/decpomdp.budget.md
      - decpomdp.cli: api/decpomdp.cli.md
      - decpomdp.commands:
          - decpomdp.commands: api/decpomdp.commands.md
          - decpomdp.commands.benchmark: api/decpomdp.commands.benchmark.md
          - decpomdp.commands.bound: api/decpomdp.commands.bound.md
          - decpomdp.commands.evaluate: api/decpomdp.commands.evaluate.md
          - decpomdp.commands.info: api/decpomdp.commands.info.md
          - decpomdp.commands.learn: api/decpomdp.commands.learn.md
          - decpomdp.commands.mmdp: api/decpomdp.commands.mmdp.md
          - decpomdp.commands.plan: api/decpomdp.commands.plan.md
          - decpomdp.commands.reproduce: api/decpomdp.commands.reproduce.md
          - decpomdp.commands.sweep: api/decpomdp.commands.sweep.md
      - decpomdp.engine:
          - decpomdp.engine: api/decpomdp.engine.md
          - decpomdp.engine.backends: api/decpomdp.engine.backends.md
          - decpomdp.engine.cells: api/decpomdp.engine.cells.md
          - decpomdp.engine.folder: api/decpomdp.engine.folder.md
          - decpomdp.engine.spec: api/decpomdp.engine.spec.md
      - decpomdp.envs:
          - decpomdp.envs: api/decpomdp.envs.md
          - decpomdp.envs.parallel: api/decpomdp.envs.parallel.md
      - decpomdp.errors: api/decpomdp.errors.md
      - decpomdp.evaluation:
          - decpomdp.evaluation: api/decpomdp.evaluation.md
          - decpomdp.evaluation.figures: api/decpomdp.evaluation.figures.md
          - decpomdp.evaluation.policies: api/decpomdp.evaluation.policies.md
          - decpomdp.evaluation.report: api/decpomdp.evaluation.report.md
          - decpomdp.evaluation.statistics: api/decpomdp.evaluation.statistics.md
      - decpomdp.io:
          - decpomdp.io: api/decpomdp.io.md
          - decpomdp.io.dpomdp: api/decpomdp.io.dpomdp.md
          - decpomdp.io.toi: api/decpomdp.io.toi.md
      - decpomdp.learning:
          - decpomdp.learning: api/decpomdp.learning.md
          - decpomdp.learning.arrays: api/decpomdp.learning.arrays.md
          - decpomdp.learning.config: api/decpomdp.learning.config.md
          - decpomdp.learning.ctde:
              - decpomdp.learning.ctde: api/decpomdp.learning.ctde.md
              - decpomdp.learning.ctde.arrays: api/decpomdp.learning.ctde.arrays.md
              - decpomdp.learning.ctde.config: api/decpomdp.learning.ctde.config.md
              - decpomdp.learning.ctde.learner: api/decpomdp.learning.ctde.learner.md
              - decpomdp.learning.ctde.memory: api/decpomdp.learning.ctde.memory.md
              - decpomdp.learning.ctde.planner_init: api/decpomdp.learning.ctde.planner_init.md
              - decpomdp.learning.ctde.reference: api/decpomdp.learning.ctde.reference.md
          - decpomdp.learning.engines: api/decpomdp.learning.engines.md
          - decpomdp.learning.factored:
              - decpomdp.learning.factored: api/decpomdp.learning.factored.md
              - decpomdp.learning.factored.arrays: api/decpomdp.learning.factored.arrays.md
              - decpomdp.learning.factored.config: api/decpomdp.learning.factored.config.md
              - decpomdp.learning.factored.learner: api/decpomdp.learning.factored.learner.md
              - decpomdp.learning.factored.reference: api/decpomdp.learning.factored.reference.md
              - decpomdp.learning.factored.result: api/decpomdp.learning.factored.result.md
              - decpomdp.learning.factored.scoring: api/decpomdp.learning.factored.scoring.md
          - decpomdp.learning.init_pomdp: api/decpomdp.learning.init_pomdp.md
          - decpomdp.learning.learner: api/decpomdp.learning.learner.md
          - decpomdp.learning.reference: api/decpomdp.learning.reference.md
          - decpomdp.learning.result: api/decpomdp.learning.result.md
          - decpomdp.learning.scoring: api/decpomdp.learning.scoring.md
          - decpomdp.learning.selection: api/decpomdp.learning.selection.md
      - decpomdp.marl:
          - decpomdp.marl: api/decpomdp.marl.md
          - decpomdp.marl.env: api/decpomdp.marl.env.md
          - decpomdp.marl.experiment: api/decpomdp.marl.experiment.md
          - decpomdp.marl.policy: api/decpomdp.marl.policy.md
          - decpomdp.marl.task: api/decpomdp.marl.task.md
      - decpomdp.models:
          - decpomdp.models: api/decpomdp.models.md
          - decpomdp.models.decpomdp: api/decpomdp.models.decpomdp.md
          - decpomdp.models.joint: api/decpomdp.models.joint.md
          - decpomdp.models.ti: api/decpomdp.models.ti.md
          - decpomdp.models.validation: api/decpomdp.models.validation.md
      - decpomdp.planning:
          - decpomdp.planning: api/decpomdp.planning.md
          - decpomdp.planning.bayes:
              - decpomdp.planning.bayes: api/decpomdp.planning.bayes.md
              - decpomdp.planning.bayes.game: api/decpomdp.planning.bayes.game.md
              - decpomdp.planning.bayes.heuristics: api/decpomdp.planning.bayes.heuristics.md
              - decpomdp.planning.bayes.stages: api/decpomdp.planning.bayes.stages.md
              - decpomdp.planning.bayes.types: api/decpomdp.planning.bayes.types.md
          - decpomdp.planning.conformance: api/decpomdp.planning.conformance.md
          - decpomdp.planning.controllers:
              - decpomdp.planning.controllers: api/decpomdp.planning.controllers.md
              - decpomdp.planning.controllers.planner: api/decpomdp.planning.controllers.planner.md
          - decpomdp.planning.exact:
              - decpomdp.planning.exact: api/decpomdp.planning.exact.md
              - decpomdp.planning.exact.bruteforce: api/decpomdp.planning.exact.bruteforce.md
              - decpomdp.planning.exact.gmaa: api/decpomdp.planning.exact.gmaa.md
          - decpomdp.planning.harness: api/decpomdp.planning.harness.md
          - decpomdp.planning.local:
              - decpomdp.planning.local: api/decpomdp.planning.local.md
              - decpomdp.planning.local.jesp: api/decpomdp.planning.local.jesp.md
              - decpomdp.planning.local.periodic: api/decpomdp.planning.local.periodic.md
          - decpomdp.planning.mbdp:
              - decpomdp.planning.mbdp: api/decpomdp.planning.mbdp.md
              - decpomdp.planning.mbdp.backup: api/decpomdp.planning.mbdp.backup.md
              - decpomdp.planning.mbdp.beliefs: api/decpomdp.planning.mbdp.beliefs.md
              - decpomdp.planning.mbdp.improve: api/decpomdp.planning.mbdp.improve.md
              - decpomdp.planning.mbdp.planner: api/decpomdp.planning.mbdp.planner.md
              - decpomdp.planning.mbdp.policy: api/decpomdp.planning.mbdp.policy.md
          - decpomdp.planning.occupancy:
              - decpomdp.planning.occupancy: api/decpomdp.planning.occupancy.md
              - decpomdp.planning.occupancy.search: api/decpomdp.planning.occupancy.search.md
          - decpomdp.planning.policies:
              - decpomdp.planning.policies: api/decpomdp.planning.policies.md
              - decpomdp.planning.policies.acting: api/decpomdp.planning.policies.acting.md
              - decpomdp.planning.policies.best_response: api/decpomdp.planning.policies.best_response.md
              - decpomdp.planning.policies.evaluate: api/decpomdp.planning.policies.evaluate.md
              - decpomdp.planning.policies.trees: api/decpomdp.planning.policies.trees.md
          - decpomdp.planning.registry: api/decpomdp.planning.registry.md
          - decpomdp.planning.relaxations:
              - decpomdp.planning.relaxations: api/decpomdp.planning.relaxations.md
              - decpomdp.planning.relaxations.mmdp: api/decpomdp.planning.relaxations.mmdp.md
              - decpomdp.planning.relaxations.pomdp: api/decpomdp.planning.relaxations.pomdp.md
          - decpomdp.planning.result: api/decpomdp.planning.result.md
      - decpomdp.policy: api/decpomdp.policy.md
      - decpomdp.problems:
          - decpomdp.problems: api/decpomdp.problems.md
          - decpomdp.problems.dectiger: api/decpomdp.problems.dectiger.md
          - decpomdp.problems.grid: api/decpomdp.problems.grid.md
          - decpomdp.problems.optima: api/decpomdp.problems.optima.md
          - decpomdp.problems.robot_grid: api/decpomdp.problems.robot_grid.md
      - decpomdp.simulate: api/decpomdp.simulate.md
      - decpomdp.statistics: api/decpomdp.statistics.md
      - decpomdp.suite:
          - decpomdp.suite: api/decpomdp.suite.md
          - decpomdp.suite.ablations: api/decpomdp.suite.ablations.md
          - decpomdp.suite.checks: api/decpomdp.suite.checks.md
          - decpomdp.suite.report: api/decpomdp.suite.report.md
          - decpomdp.suite.runner: api/decpomdp.suite.runner.md
          - decpomdp.suite.spec: api/decpomdp.suite.spec.md
          - decpomdp.suite.table1: api/decpomdp.suite.table1.md
          - decpomdp.suite.tasks: api/decpomdp.suite.tasks.md
      - decpomdp.sweeps:
          - decpomdp.sweeps: api/decpomdp.sweeps.md
          - decpomdp.sweeps.cells: api/decpomdp.sweeps.cells.md
          - decpomdp.sweeps.runner: api/decpomdp.sweeps.runner.md
          - decpomdp.sweeps.spec: api/decpomdp.sweeps.spec.md
          - decpomdp.sweeps.summary: api/decpomdp.sweeps.summary.md
          - decpomdp.sweeps.tasks: api/decpomdp.sweeps.tasks.md
