format: jb-book
root: book/intro
parts:
  - caption: Foundations
    chapters:
      - file: book/01_recap
      - file: book/02_values
      - file: book/03_actor_critic_loop
  - caption: Estimating value
    chapters:
      - file: book/04_monte_carlo
      - file: book/05_td
      - file: book/06_nstep_gae
      - file: book/07_discounting
  - caption: The algorithm
    chapters:
      - file: book/08_full_algorithm
  - caption: Reusing data
    chapters:
      - file: book/09_ppo
        sections:
          - file: book/09_ppo_appendix
      - file: book/10_sac
        sections:
          - file: book/10_sac_appendix
      - file: book/11_ppo_vs_sac
        sections:
          - file: book/11_ppo_vs_sac_appendix
  - caption: Summary
    chapters:
      - file: book/12_cheat_sheet
  - caption: Appendix
    chapters:
      - file: book/numbers
