// Integer square root, root = floor(sqrt(value)), PER_CYCLE result bits a clock; busy for
// ceil(OUT_BITS / PER_CYCLE) cycles after start, then done for one cycle with the root.
// PER_CYCLE 1: restoring, one trial subtraction a cycle.
// PER_CYCLE 2: a base-4 digit a cycle. With q the root so far and rem' the remainder with the next four
// radicand bits brought down, the digit d is the largest with (4q + d)^2 - (4q)^2 = 8qd + d^2 <= rem':
// three trials side by side, 8q + 1, 16q + 4 and 24q + 9 = 8(3q + 1) + 1, each a concatenation of q or of
// a register r = 3q + 1 (built for base 4 only), so no adder comes before a subtraction; each
// subtraction's borrow picks the digit, and the new remainder, q and r are muxes of values computed beside
// them (r's four candidates 4r - 3, 4r, 4r + 3, 4r + 6 from the registered r). A start clears the state
// through the registers' synchronous reset and set, not through a mux after the subtractions.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_isqrt #(
    parameter IN_BITS = `GNG_DIST2_BITS,           // the radicand's width: 2 or more
    parameter PER_CYCLE = `GNG_SQRT_BITS_PER_CYCLE  // result bits a cycle: 1 (restoring) or 2 (base 4)
) (
    input  wire                       clk,
    input  wire                       rst,
    input  wire                       start,
    input  wire [IN_BITS-1:0]         value,
    output reg                        done,
    output reg  [(IN_BITS+1)/2-1:0]   root
);
    localparam OUT_BITS = (IN_BITS + 1) / 2;
    localparam STEPS = (OUT_BITS + PER_CYCLE - 1) / PER_CYCLE;
    localparam PAD_BITS = 2 * STEPS * PER_CYCLE;   // the radicand padded to whole steps
    localparam QW = OUT_BITS;                      // the root so far (the padding's digits are 0)
    // the remainder after a step is at most 2q < 2^(QW + 1), so with the next 2 PER_CYCLE bits brought
    // down it is below 2^(QW + 2 PER_CYCLE + 1): RW bits, and its subtractions RW + 1 (a carry chain of
    // ceil((RW + 1) / 4) CARRY4s, the longest path of this module)
    localparam RW = QW + 2 * PER_CYCLE + 1;
    localparam CW = $clog2(STEPS + 1);

    generate
        if (IN_BITS < 2) begin : g_bad_in
            IN_BITS_must_be_at_least_2 bad_parameter();
        end
        if (PER_CYCLE != 1 && PER_CYCLE != 2) begin : g_bad_per_cycle
            PER_CYCLE_must_be_1_or_2 bad_parameter();
        end
    endgenerate

    reg  [PAD_BITS-1:0] radicand;
    reg  [QW:0]         rem;     // at most 2q
    reg  [QW-1:0]       q;
    reg  [CW-1:0]       left;
    wire                step = (left != 0);
    wire                last = (left == 1);

    // the next remainder and root, by the method PER_CYCLE names
    /* verilator lint_off UNUSEDSIGNAL */  // bits the bounds keep 0: rem_n's above 2q, qs's above the root's
    wire [RW-1:0]       rem_n;
    wire [QW-1:0]       q_n;
    generate
        if (PER_CYCLE == 1) begin : g_radix2
            wire [RW-1:0] brought = {rem, radicand[PAD_BITS-1 -: 2]};
            wire [RW:0]   d1 = {1'b0, brought} - {{(RW-QW-1){1'b0}}, q, 2'b01};
            wire [QW:0]   qs = {q, !d1[RW]};
            assign rem_n = d1[RW] ? brought : d1[RW-1:0];
            assign q_n = qs[QW-1:0];
        end else begin : g_radix4
            reg  [QW+1:0] r;  // 3q + 1, cleared with q (to 1)
            wire [RW-1:0] brought = {rem, radicand[PAD_BITS-1 -: 4]};
            wire [RW:0]   d1 = {1'b0, brought} - {{(RW-QW-2){1'b0}}, q, 3'b001};
            wire [RW:0]   d2 = {1'b0, brought} - {{(RW-QW-3){1'b0}}, q, 4'b0100};
            wire [RW:0]   d3 = {1'b0, brought} - {{(RW-QW-4){1'b0}}, r, 3'b001};
            wire          ge1 = !d1[RW], ge2 = !d2[RW], ge3 = !d3[RW];
            wire [QW+1:0] r4 = {r[QW-1:0], 2'b00};  // 4r, modulo 2^(QW+2) as r_n is
            wire [QW+1:0] qs = {q, ge2, ge3 || (ge1 && !ge2)};
            assign rem_n = ge3 ? d3[RW-1:0] : ge2 ? d2[RW-1:0] : ge1 ? d1[RW-1:0] : brought;
            assign q_n = qs[QW-1:0];
            wire [QW+1:0] r_n = ge3 ? r4 + 6 : ge2 ? r4 + 3 : ge1 ? r4 : r4 - 3;
            always @(posedge clk) begin
                if (rst || start) r <= {{(QW+1){1'b0}}, 1'b1};
                else if (step) r <= r_n;
            end
        end
    endgenerate
    /* verilator lint_on UNUSEDSIGNAL */

    always @(posedge clk) begin
        done <= step && last && !rst && !start;
        if (rst || start) begin
            rem <= {(QW+1){1'b0}};
            q <= {QW{1'b0}};
        end else if (step) begin
            rem <= rem_n[QW:0];
            q <= q_n;
        end
        if (rst) begin
            left <= {CW{1'b0}};
            radicand <= {PAD_BITS{1'b0}};
            root <= {OUT_BITS{1'b0}};
        end else if (start) begin
            radicand <= {{(PAD_BITS-IN_BITS){1'b0}}, value};
            left <= STEPS[CW-1:0];
        end else if (step) begin
            radicand <= radicand << (2 * PER_CYCLE);
            left <= left - 1'b1;
            if (last) root <= q_n[OUT_BITS-1:0];
        end
    end
endmodule

`default_nettype wire
