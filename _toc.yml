format: jb-book
root: book/intro
parts:
  - caption: Foundations
    chapters:
      - file: book/01_recap
      - file: book/02_values
