# Hand-written (not regenerated). Builds the static library, the example and runs the C test.
CC ?= gcc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic -Werror -Wno-unused-parameter -ffp-contract=off

all: libflexarm.a flexarm_main

flexarm.o: flexarm.c flexarm.h
	$(CC) $(CFLAGS) -c flexarm.c -o $@

libflexarm.a: flexarm.o
	ar rcs $@ $^

flexarm_main: main.c libflexarm.a
	$(CC) $(CFLAGS) main.c -L. -lflexarm -lm -o $@

# The C test: the designed scenario must stay finite and end near the reference.
test: flexarm_main
	./flexarm_main params_designed.txt 20 2.5e-4 > designed.csv
	tail -n 1 designed.csv | awk -F, '{ e = $$2 - $$3; if (e < 0) e = -e; if (e > 0.05) exit 1 }'
	./flexarm_main params_paper.txt 0.01 2.5e-4 > paper.csv || test $$? -eq 3

clean:
	rm -f flexarm.o libflexarm.a flexarm_main designed.csv paper.csv

.PHONY: all test clean
